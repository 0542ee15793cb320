# The paper's optimised action set (section 3.1): steer by 0, +-15 or +-30 deg, fixed step.
defaults:
  - kinematic
  - _self_

action_space: discrete5
