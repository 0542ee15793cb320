# @package _global_
# The paper's dynamic setting (section 3): the 3-DOF model under all three ocean disturbances at
# once: the wave forces tau_w of Table 3, a 0.5 m/s current from east to west and an 8 m/s wind
# from the north (env.fossen.wave / current / wind and their speeds and directions).
#   usv-train +experiment=dynamic_disturbed
defaults:
  - override /env: fossen3dof

env:
  fossen:
    disturbances: true
