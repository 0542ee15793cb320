# @package _global_
# The distance term measured along the exact shortest route round the obstacles instead of the
# straight line (usv_rl/routes.py). Still potential-based: under the paper's env.collision=block
# an episode's distance terms sum to (route at the start - route at the end) / step, the same for
# every path between the same two points, but each step now pays for progress along the way the
# shortest path goes. A reward setting, so every learner in a table gets it alike (how it did:
# docs/results/log.md, "Exploring starts: the results").
#   usv-table4 +experiment=shortest_route_reward
reward:
  distance_measure: shortest_route
