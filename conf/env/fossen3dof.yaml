# The 3-DOF model of eqs. (9)-(15) with Table 3, driven by a heading/surge controller,
# with the paper's ocean disturbances: tau_w of Table 3, a 0.5 m/s current from east to
# west and an 8 m/s wind from the north. Every disturbance can be switched off here.
defaults:
  - kinematic
  - _self_

dynamics: fossen3dof
