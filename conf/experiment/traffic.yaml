# @package _global_
# Traffic: train among random encounters (head-on, overtaking, crossing from either side; 1 to 3
# target ships per episode, drawn at every reset) on random cluttered maps, with speed control,
# the per-beam speed of what each beam hit and the three ships of highest collision risk in
# the observation (beside the paper's 19-D; without the default's turn sign, as its README
# figures were measured). Held-out maps get their own random encounters.
#   usv-train +experiment=traffic
defaults:
  - override /map: random
  - override /traffic: random

env:
  speed_control: true
  observation: [position, yaw_to_goal, ranges, beam_speed, nearest_ships]
budget:
  stop_when_solved: false  # the check's target knows nothing of traffic: train the budget
