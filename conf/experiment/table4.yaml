# @package _global_
# Table 4 of the paper: DDPG, the full Actor-Critic baseline (A2C) and A* on the paper's map, the
# learners trained with 5 seeds on the default budget, every method scored greedily by the same
# evaluation (schema of the table4 node: usv_rl.table4.Table4Config).
#   usv-table4                                  # this experiment, written to outputs/table4/<time>
#   usv-table4 preset=quick out_dir=DIR         # a few-minute version for CI
#   usv-table4 map=random                       # generalisation: also scored on held-out maps
defaults:
  - override /map: paper
  - override /budget: default

table4:
  methods: [ddpg, a2c, astar]
  seeds: [0, 1, 2, 3, 4]
  smooth: 25
  astar_clearance: null
