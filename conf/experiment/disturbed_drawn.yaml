# @package _global_
# The disturbed 3-DOF world with a new sea every episode: each boat's current (0-0.5 m/s, any
# direction) and wind (0-8 m/s, from any direction) are drawn at each reset from the seeded env
# generator, the waves of Table 3 as in dynamic_disturbed; the observation is the paper's 19-D and
# the boat's velocities through the water (u, v, r) and its course-over-ground error, which is
# what a policy needs to see the drift it has to hold its course against (23-D; without the
# default's turn sign, as its figures in docs/results/log.md were measured).
#   usv-train +experiment=disturbed_drawn
defaults:
  - dynamic_disturbed

env:
  fossen:
    current_speed_mps_range: [0.0, 0.5]
    current_toward_deg_range: [-180.0, 180.0]
    wind_speed_mps_range: [0.0, 8.0]
    wind_from_deg_range: [-180.0, 180.0]
  observation: [position, yaw_to_goal, ranges, velocity, course_error]
