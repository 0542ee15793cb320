# SAC from TorchRL parts in the loop every learner shares. Every field, its default and its
# meaning: usv_rl/algos/sac.py, SACConfig.
defaults:
  - sac_schema
  - _self_
