# DDPG as in the paper (sections 2.1, 3.2.2, 3.2.3; Algorithm 1), from TorchRL parts: 19-256-256-2
# actor, OU exploration, 8-step macro reward, prioritised replay. Every field, its default and
# its meaning: usv_rl/algos/ddpg.py, DDPGConfig.
defaults:
  - ddpg_schema
  - _self_
