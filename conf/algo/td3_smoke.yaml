# TD3 with 4 boats, small batches and a small buffer: training runs of seconds, for tests, CI,
# usv-table4 preset=quick and checking an install (with budget=smoke).
defaults:
  - td3
  - _self_

num_envs: 4
frames_per_batch: 256
init_random_frames: 512
batch_size: 64
buffer_size: 8192
utd_ratio: 0.05
