map:
  source: random
  name: random
  size:
  - 320
  - 320
  cell_size_m: 5.0
  start: null
  goal: null
  start_heading_deg: null
  obstacles: []
  path: null
  clearance_cells: 1.0
  resample: per_episode
  pool_size: 256
  seed: 0
  random:
    n_obstacles:
    - 10
    - 20
    obstacle_size_cells:
    - 10.0
    - 50.0
    placement: corners
    corner_margin_cells: 20.0
    min_start_goal_distance_cells: 150.0
    max_tries: 100
env:
  dynamics: kinematic
  kinematic:
    max_turn_deg: 30.0
    step_cells: 5.0
    min_speed_fraction: 0.2
  fossen:
    m11: 19.0
    m22: 35.2
    m33: 4.2
    m23: 0.0
    m32: 0.0
    d11: 4.0
    d22: 4.0
    d33: 1.0
    d23: 0.0
    d32: 0.0
    dt_s: 10.0
    n_substeps: 40
    integrator: compiled
    u_max_mps: 2.5
    min_speed_fraction: 0.2
    max_turn_deg: 30.0
    kp_surge: 0.5
    kp_heading: 6.0
    kd_heading: 5.0
    yaw_compensation: true
    tau_u_max: 20.0
    tau_r_max: 50.0
    disturbances: false
    wave: true
    wave_gain: 1.0
    current: true
    current_speed_mps: 0.5
    current_toward_deg: 180.0
    wind: true
    wind_speed_mps: 8.0
    wind_from_deg: 90.0
    current_speed_mps_range: null
    current_toward_deg_range: null
    wind_speed_mps_range: null
    wind_from_deg_range: null
    wind_drag_x: 0.005
    wind_drag_y: 0.015
    wind_drag_n: 0.002
  action_space: continuous
  speed_control: false
  n_rays: 16
  rays_per_beam: 1
  max_range_cells: 120.0
  goal_radius_cells: 5.0
  max_steps: 500
  collision: terminate
  turn_threshold_deg: 10.0
  start_jitter_cells: 0.0
  start_heading_jitter_deg: 0.0
  start_anywhere_fraction: 0.5
  start_clearance_cells: 5.0
  compiled_sensor: false
  compiled_step: false
  observation:
  - position
  - yaw_to_goal
  - ranges
reward:
  name: shaped
  goal: 100.0
  collision: -5.0
  distance: 1.0
  distance_mode: potential
  distance_measure: straight_line
  yaw: 0.5
  yaw_offset: 1.0
  yaw_reference: goal
  steering: 2.0
  steering_offset: 1.0
  clearance: 0.0
  clearance_margin_cells: 5.0
  step: -0.05
  turn: 0.0
  turn_start: -3.0
logger:
  backend: none
  experiment: usv-rl
  tracking_uri: null
  store_dir: outputs
  artifact_dir: null
  run_name: null
  log_every: 1
algo:
  collector_workers: 1
  compile: false
  amp: false
  staggered_start: false
  name: ddpg
  hidden_sizes:
  - 512
  - 512
  activation: relu
  actor_lr: 0.001
  critic_lr: 0.001
  weight_decay: 0.0
  grad_clip: null
  gamma: 0.99
  tau: 0.005
  batch_size: 256
  buffer_size: 1000000
  n_steps: 8
  replay: prioritized
  alpha: 0.6
  beta: 0.4
  beta_final: 1.0
  beta_annealing_frames: 200000
  slice_len: 8
  total_frames: 200000
  num_envs: 16
  frames_per_batch: 1024
  init_random_frames: 10240
  utd_ratio: 0.25
  eval_every: 5
  ou_theta: 0.15
  ou_sigma: 0.2
  ou_sigma_min: 0.05
  ou_annealing_frames: 150000
  ou_dt: 1.0
  actor_smoothness_weight: 0.0
  actor_smoothness_sigma: 0.05
budget:
  name: default
  total_frames: null
  max_episodes: null
  max_minutes: null
  checkpoint_every: 25
  eval_episodes: 20
  eval_maps: 50
  eval_map_seed: 10000
  eval_imazu_cases: []
  eval_every: null
  check_seed_offset: 100000
  check_maps: 50
  check_map_seed: 30000
  confirm_checks: 1
  stop_when_solved: false
  solved_success_rate: 0.95
  solved_path_ratio: 1.1
  solved_max_turns: 3.0
  keep_best: true
  eval_start_jitter_cells: 1.0
  eval_start_heading_jitter_deg: 10.0
  threads: 1
traffic:
  mode: none
  n_ships: 3
  ship_length_cells: 8.0
  case: null
  own_distance_cells: 120.0
  random:
    kinds:
    - head_on
    - overtaking
    - crossing_give_way
    - crossing_stand_on
    min_ships: 1
    tcpa_steps:
    - 20.0
    - 50.0
    dcpa_cells:
    - 0.0
    - 6.0
    speed_ratio:
    - 0.7
    - 1.2
    overtaken_speed_ratio:
    - 0.3
    - 0.6
    head_on_deg: 3.0
    overtaking_deg: 10.0
    crossing_deg:
    - 45.0
    - 135.0
  give_way:
    enabled: false
    turn_deg: 30.0
    dcpa_cells: 10.0
    tcpa_steps: 20.0
  route:
    legs: 1
    leg_steps: 60.0
    turn_deg:
    - -45.0
    - 45.0
  encounter:
    head_on_deg: 5.0
    abaft_beam_deg: 22.5
  domain:
    fore_cells: 16.0
    aft_cells: 6.0
    starboard_cells: 10.0
    port_cells: 6.0
  colreg:
    encounter_range_cells: 100.0
    manoeuvre_deg: 30.0
    speed_reduction: 0.5
    early_range_cells: 60.0
    action_range_cells: 30.0
    keep_deg: 5.0
    keep_speed: 0.1
  nearest_ships: 3
  risk_horizon_steps: 30.0
seed: 2
device: cpu
resume: null
