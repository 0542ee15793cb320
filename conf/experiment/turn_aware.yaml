# @package _global_
# The default (shaped reward with its cost per turn start) with the previous step's turning sign
# added to the observation (20-D), so that the turn-start cost is Markov for the agent; the
# default's 19-D observation is the paper's and leaves it out.
#   usv-train +experiment=turn_aware
env:
  observation: [position, yaw_to_goal, ranges, turn_direction]
