# TD3 from TorchRL parts in the loop every learner shares. Every field, its default and its
# meaning: usv_rl/algos/td3.py, TD3Config.
defaults:
  - td3_schema
  - _self_
