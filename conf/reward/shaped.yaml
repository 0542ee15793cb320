# The default: the paper's terms made unfarmable. Potential-based distance shaping telescopes
# to (d_start - d_end) / step over an episode; the angle terms are cos - 1 <= 0 (penalties only);
# a small cost per step makes a shorter path strictly better; a cost on each turn start (once per
# counted turn, |dpsi| >= env.turn_threshold_deg) buys the paper's few turns.
defaults:
  - schema
  - _self_

name: shaped
goal: 100.0
collision: -2.0
distance: 1.0
distance_mode: potential
yaw: 0.5
yaw_offset: 1.0
steering: 2.0
steering_offset: 1.0
step: -0.05
turn: 0.0
turn_start: -3.0
