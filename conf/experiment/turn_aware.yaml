# @package _global_
# The paper map, default shaped reward plus a cost of 3 on every turn start (once per counted
# turn), with the previous step's turning sign in the observation (20-D) so that the cost is
# Markov for the agent; a longer budget.
#   usv-train +experiment=turn_aware
env:
  observation: [position, yaw_to_goal, ranges, turn_direction]

reward:
  turn_start: -3.0

budget:
  total_frames: 100000
