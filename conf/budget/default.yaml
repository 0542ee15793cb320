# The default budget: what reaches the targets fastest on a 2-core CPU (see README).
defaults:
  - schema
  - _self_

name: default
total_frames: 200000
checkpoint_every: 25
