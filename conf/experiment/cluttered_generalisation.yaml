# @package _global_
# Generalisation: train on random cluttered maps, a new one from the pool at every episode, and
# evaluate on held-out random maps drawn from a different seed (never seen in training).
#   usv-train +experiment=cluttered_generalisation
defaults:
  - override /map: random

map:
  resample: per_episode
  pool_size: 256
  seed: 0

budget:
  stop_when_solved: false  # the path and turn target is the paper map's; train the whole budget
  eval_maps: 50
  eval_map_seed: 10000
