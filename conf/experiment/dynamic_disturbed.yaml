# @package _global_
# The paper's dynamic setting (section 3): the Fossen 3-DOF model of eqs. (9)-(15) with Table 3,
# driven by the heading/surge controller, under all three ocean disturbances at once: the wave
# forces tau_w of Table 3, a 0.5 m/s current from east to west and an 8 m/s wind from the north.
#   usv-train +experiment=dynamic_disturbed
defaults:
  - override /env: fossen3dof

env:
  fossen:
    disturbances: true
    wave: true
    current: true
    current_speed_mps: 0.5
    current_toward_deg: 180.0
    wind: true
    wind_speed_mps: 8.0
    wind_from_deg: 90.0
