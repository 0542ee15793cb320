# @package _global_
# The distance term measured along the exact shortest route round the obstacles instead of the
# straight line (usv_rl/routes.py). Still potential-based: an episode's distance terms still sum
# to (route at the start - route at the end) / step, so no path's return changes by more than
# that, but each step now pays for progress along the way the shortest path goes. A reward
# setting, so every learner in a table gets it alike (README, "The reward").
#   usv-table4 +experiment=shortest_route_reward
reward:
  distance_measure: shortest_route
