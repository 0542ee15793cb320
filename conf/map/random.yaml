# Random maps: each env pre-generates `pool_size` solvable maps from `seed`; with
# resample=per_episode every reset draws one of them (resample=fixed keeps the first).
defaults:
  - schema
  - _self_

source: random
name: random
size: [320, 320]
cell_size_m: 5.0
clearance_cells: 1.0
resample: per_episode
pool_size: 256
seed: 0
random:
  n_obstacles: [10, 20]
  obstacle_size_cells: [10.0, 50.0]
  placement: corners
  corner_margin_cells: 20.0
  min_start_goal_distance_cells: 150.0
  max_tries: 100
