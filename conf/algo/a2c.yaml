# The paper's full Actor-Critic baseline (Table 4): A2C with GAE, from TorchRL parts. TanhNormal
# policy on the continuous action (env=kinematic / fossen3dof), categorical on env=discrete5.
# Every field, its default and its meaning: usv_rl/algos/a2c.py, A2CConfig.
defaults:
  - a2c_schema
  - _self_
