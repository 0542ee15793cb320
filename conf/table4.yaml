# usv-table4 [preset=quick methods=[ddpg,a2c,astar] seeds=[0,1,2] out_dir=DIR from_sweep=...]:
# the paper's Table 4 and Figures 4-6 with seeds and 95% intervals. Every other override applies
# to every method (e.g. map=random: learners trained on random maps).
defaults:
  - config
  - table4_schema
  - planner: astar
  - preset: full
  - _self_

hydra:
  run:
    dir: ${out_dir}
  help:
    app_name: usv-table4
    header: |-
      usv-table4: train DDPG and A2C on several seeds, plan and sail A*, score all of them with the
      same greedy evaluation and write Table 4 (md, csv, json) with Figures 4-6.
