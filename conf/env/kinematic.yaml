# The paper's simulation step (section 3.3): turn by steer * 30 deg, then advance 5 cells (25 m).
defaults:
  - schema
  - _self_

dynamics: kinematic
action_space: continuous
speed_control: false
n_rays: 16
max_range_cells: 60.0
goal_radius_cells: 5.0
max_steps: 500
collision: block
turn_threshold_deg: 10.0
observation: [position, yaw_to_goal, ranges]
kinematic:
  max_turn_deg: 30.0
  step_cells: 5.0
