# PPO from TorchRL parts in the loop every learner shares. Every field, its default and its
# meaning: usv_rl/algos/ppo.py, PPOConfig.
defaults:
  - ppo_schema
  - _self_
