# The paper's five terms, literally (section 3.2.2). Note: cos(dpsi) >= cos(30 deg) ~ 0.87,
# so circling earns ~+0.9 a step and out-earns reaching the goal over 500 steps.
defaults:
  - schema
  - _self_

name: paper
goal: 100.0
collision: -2.0
distance: 1.0
distance_mode: sign
yaw: 1.0
yaw_offset: 0.0
steering: 1.0
steering_offset: 0.0
step: 0.0
turn: 0.0
turn_start: 0.0
