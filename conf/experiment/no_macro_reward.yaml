# @package _global_
# Ablation of the paper's DDPG additions (section 3.2.2): plain one-step DDPG targets instead of
# the 8-step macro reward, and uniform instead of prioritised replay.
#   usv-train +experiment=no_macro_reward
defaults:
  - override /algo: ddpg

algo:
  n_steps: 1
  replay: uniform
