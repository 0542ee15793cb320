# A run of well under a minute, for tests and for checking an install.
defaults:
  - schema
  - _self_

name: smoke
total_frames: 2048
checkpoint_every: 1
eval_episodes: 2
eval_maps: 2
