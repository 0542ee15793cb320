# DDPG as in the paper (sections 2.1, 3.2.2, 3.2.3; Algorithm 1), from TorchRL parts: 256-256
# actor (20-256-256-2 on the default observation, the paper's 19 with +experiment=paper_observation),
# OU exploration, 8-step macro reward, prioritised replay. Every field, its default and
# its meaning: usv_rl/algos/ddpg.py, DDPGConfig.
defaults:
  - ddpg_schema
  - _self_
