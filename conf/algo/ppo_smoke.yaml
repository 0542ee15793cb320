# PPO with 4 boats and small batches: training runs of seconds, for tests, CI, usv-table4
# preset=quick and checking an install (with budget=smoke).
defaults:
  - ppo
  - _self_

num_envs: 4
frames_per_batch: 256
minibatch_size: 128
epochs: 2
