# The default budget: what reaches the targets fastest on a 2-core CPU (see README).
defaults:
  - schema
  - _self_

name: default
total_frames: 100000  # at most; training stops at the first greedy check meeting the target
eval_every: 5  # greedy checks on the training map (their own jittered starts), logged as greedy/*
stop_when_solved: true
checkpoint_every: 25
