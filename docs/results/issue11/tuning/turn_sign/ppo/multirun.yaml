hydra:
  run:
    dir: outputs/runs/${now:%Y-%m-%d_%H-%M-%S}_${usv_rl.suffix:}
  sweep:
    dir: /work/runs/sweeps20/ppo
    subdir: ${hydra.job.num}
  launcher:
    _target_: hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher
    n_jobs: 1
    backend: null
    prefer: processes
    require: null
    verbose: 0
    timeout: null
    pre_dispatch: 2*n_jobs
    batch_size: auto
    temp_folder: null
    max_nbytes: null
    mmap_mode: r
  sweeper:
    _target_: hydra._internal.core_plugins.basic_sweeper.BasicSweeper
    max_batch_size: null
    params:
      algo.lr: 1e-3,3e-4
      algo.init_scale: 0.3,1.0
  help:
    app_name: usv-train
    header: 'usv-train: train a learner on a map, tracked in MLflow; every setting
      below is a Hydra

      override, e.g. `usv-train algo=a2c map=harbor seed=1` or `usv-train -m seed=0,1,2`.'
    footer: 'Powered by Hydra (https://hydra.cc)

      Use --hydra-help to view Hydra specific help

      '
    template: '${hydra.help.header}

      == Configuration groups ==

      Compose your configuration from those groups (group=option)


      $APP_CONFIG_GROUPS


      == Config ==

      Override anything in the config (foo.bar=value)


      $CONFIG


      ${hydra.help.footer}

      '
  hydra_help:
    template: 'Hydra (${hydra.runtime.version})

      See https://hydra.cc for more info.


      == Flags ==

      $FLAGS_HELP


      == Configuration groups ==

      Compose your configuration from those groups (For example, append hydra/job_logging=disabled
      to command line)


      $HYDRA_CONFIG_GROUPS


      Use ''--cfg hydra'' to Show the Hydra config.

      '
    hydra_help: ???
  hydra_logging:
    version: 1
    formatters:
      simple:
        format: '[%(asctime)s][HYDRA] %(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stdout
    root:
      level: INFO
      handlers:
      - console
    loggers:
      logging_example:
        level: DEBUG
    disable_existing_loggers: false
  job_logging:
    version: 1
    formatters:
      simple:
        format: '%(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stdout
    root:
      level: INFO
      handlers:
      - console
    disable_existing_loggers: false
  env: {}
  mode: MULTIRUN
  searchpath: []
  callbacks:
    mlflow:
      _target_: usv_rl.tracking.MultirunMLflowCallback
  output_subdir: .hydra
  overrides:
    hydra:
    - hydra/launcher=joblib
    - hydra.launcher.n_jobs=1
    - hydra.sweep.dir=/work/runs/sweeps20/ppo
    - hydra.mode=MULTIRUN
    task:
    - +experiment=tune_ppo
    - logger=none
    - budget.threads=1
  job:
    name: train
    chdir: null
    override_dirname: +experiment=tune_ppo,budget.threads=1,logger=none
    id: ???
    num: ???
    config_name: config
    env_set: {}
    env_copy: []
    config:
      override_dirname:
        kv_sep: '='
        item_sep: ','
        exclude_keys: []
  runtime:
    version: 1.3.8
    version_base: '1.3'
    cwd: /work/wt-sweep
    config_sources:
    - path: hydra.conf
      schema: pkg
      provider: hydra
    - path: /work/wt-sweep/usv_rl/conf
      schema: file
      provider: main
    - path: ''
      schema: structured
      provider: schema
    output_dir: ???
    choices:
      experiment: tune_ppo
      traffic: none
      budget: default
      logger: none
      algo: ppo
      reward: shaped
      env: kinematic
      map: paper
      hydra/env: default
      hydra/callbacks: null
      hydra/job_logging: stdout
      hydra/hydra_logging: default
      hydra/hydra_help: default
      hydra/help: default
      hydra/sweeper: basic
      hydra/launcher: joblib
      hydra/output: default
  verbose: false
map:
  source: inline
  name: paper
  size:
  - 320
  - 320
  cell_size_m: 5.0
  start:
  - 20.0
  - 20.0
  goal:
  - 300.0
  - 300.0
  start_heading_deg: null
  obstacles:
  - - 90
    - 110
    - 170
    - 230
  - - 150
    - 90
    - 230
    - 170
  - - 35
    - 45
    - 105
    - 75
  - - 225
    - 240
    - 290
    - 270
  - - 20
    - 110
    - 60
    - 150
  - - 30
    - 265
    - 75
    - 300
  - - 140
    - 250
    - 185
    - 290
  - - 120
    - 20
    - 165
    - 55
  - - 200
    - 60
    - 235
    - 110
  - - 260
    - 120
    - 300
    - 165
  - - 230
    - 15
    - 285
    - 45
  - - 285
    - 200
    - 315
    - 230
  path: null
  clearance_cells: 1.0
  resample: fixed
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
  max_range_cells: 60.0
  goal_radius_cells: 5.0
  max_steps: 500
  collision: block
  turn_threshold_deg: 10.0
  start_jitter_cells: 0.0
  start_heading_jitter_deg: 0.0
  start_anywhere_fraction: 0.0
  start_clearance_cells: 5.0
  shield_steps: 0
  shield_candidates: 9
  compiled_sensor: false
  compiled_step: false
  observation:
  - position
  - yaw_to_goal
  - ranges
  - turn_direction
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
  shield: 0.0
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
  name: ppo
  hidden_sizes:
  - 256
  - 256
  activation: tanh
  init_scale: 1.0
  min_scale: 0.0001
  policy_scale: state
  loc_bound: null
  lr: 0.001
  actor_lr: null
  actor_start_frames: 0
  target_kl: null
  kl_rate_factor: 1.5
  kl_min_lr: 1.0e-06
  kl_max_lr: 0.01
  anneal_lr: false
  lr_annealing_frames: 1000000
  max_grad_norm: 0.5
  gamma: 0.99
  reward_scale: 0.01
  gae_lambda: 0.95
  normalize_advantage: true
  entropy_coef: 0.001
  critic_coef: 0.5
  critic_loss: l2
  samples_mc_entropy: 1
  noise_correlation: 0.0
  total_frames: 1000000
  num_envs: 256
  frames_per_batch: 4096
  init_random_frames: 0
  eval_every: 25
  clip_epsilon: 0.2
  epochs: 4
  minibatch_size: 1024
budget:
  name: default
  total_frames: null
  max_episodes: null
  max_minutes: 15.0
  checkpoint_every: 25
  eval_episodes: 20
  eval_maps: 20
  eval_map_seed: 10000
  eval_shield_steps: 0
  eval_imazu_cases: []
  eval_every: null
  check_seed_offset: 100000
  check_maps: 0
  check_map_seed: 30000
  check_shield_steps: null
  confirm_checks: 1
  stop_when_solved: true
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
seed: 100
device: cpu
resume: null
