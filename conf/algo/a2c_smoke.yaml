# A2C with 4 boats and small batches: training runs of seconds, for tests, CI, usv-table4
# preset=quick and checking an install (with budget=smoke).
defaults:
  - a2c
  - _self_

num_envs: 4
frames_per_batch: 256
