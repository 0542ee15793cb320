# @package _global_
# Exploring starts: half the training episodes start anywhere free (at least
# env.start_clearance_cells from obstacles, the border and the goal) with a random heading, the
# rest at the map's start. Evaluations, checks, planners and figures still start at the map's
# start. It helps DDPG on the paper map and breaks A2C, so it is not the default (docs/results/log.md,
# "Exploring starts: the results").
#   usv-table4 +experiment=exploring_starts
env:
  start_anywhere_fraction: 0.5
