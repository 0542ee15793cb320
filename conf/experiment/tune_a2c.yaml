# @package _global_
# The tuning sweep every learner gets (docs/results/log.md, "Fair tuning"): 2 x 2 = 4 configurations of
# its learning rate and its policy's starting spread, on the tuning seed 100 (Table 4 reports seeds 0-4), default reward and budget
# (A2C's lr is the critic's rate and where its actor's adapted rate starts, algo.target_kl):
#   usv-train -m +experiment=tune_a2c
#   python benchmarks/bench_tuning.py outputs/multirun/<that sweep's folder>
defaults:
  - override /algo: a2c

seed: 100
hydra:
  sweeper:
    params:
      algo.lr: 1e-3,3e-4
      algo.init_scale: 0.3,1.0
