# The paper's five terms, literally (section 3.2.2): goal +100 as in the default, collision -2,
# distance +-1, the angle terms cos(alpha) and cos(dpsi) without offsets, no step or turn cost.
# Note: cos(dpsi) >= cos(30 deg) ~ 0.87, so circling earns ~+0.9 a step and out-earns reaching
# the goal over 500 steps.
name: paper
collision: -2.0
distance_mode: sign
yaw: 1.0
yaw_offset: 0.0
steering: 1.0
steering_offset: 0.0
step: 0.0
turn_start: 0.0
