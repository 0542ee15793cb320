# @package _global_
# The default reward with a cost of 2 on each turn start instead of 3, for every learner of a
# table alike: tried on DDPG's seeds that miss the path target at the default (docs/results/log.md, "A cheaper
# turn start").
#   usv-table4 +experiment=cheaper_turn_start
reward:
  turn_start: -2.0
