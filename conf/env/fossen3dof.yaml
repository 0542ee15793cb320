# The calm 3-DOF model of eqs. (9)-(15) with Table 3, driven by a heading/surge controller
# (env.fossen: usv_rl/dynamics.py, Fossen3DOFParams). +experiment=dynamic_disturbed adds the
# paper's ocean disturbances.
defaults:
  - kinematic
  - _self_

dynamics: fossen3dof
