# The default budget: what reaches the targets fastest on a 2-core CPU (see README).
defaults:
  - schema
  - _self_

name: default
total_frames: 60000
eval_every: 10  # greedy checks on the training map, logged as greedy/*
checkpoint_every: 25
