# @package _global_
# The reward follows the exact shortest route round the obstacles (usv_rl/routes.py): the
# distance term measures the route instead of the straight line (as +experiment=shortest_route_reward)
# and the yaw term the angle to the route's first node (the goal where it is in sight, else the
# corner the route rounds first) instead of to the goal, so that neither term points into the
# obstacle in between. A reward setting, so every learner in a table gets it alike (how it did:
# docs/results/log.md, "Exploring starts: the results").
#   usv-table4 +experiment=follow_route_reward
reward:
  distance_measure: shortest_route
  yaw_reference: route
