# @package _global_
# The default reward with a cost of 0.2 on each step instead of 0.05, for every learner of a
# table alike: tried because DDPG's seeds that miss the path target at the default sail a route
# one or two 25 m steps too long, which the default's step cost values at 0.05 a step
# (docs/results/log.md, "A dearer step").
#   usv-table4 +experiment=dearer_step
reward:
  step: -0.2
