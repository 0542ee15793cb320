# @package _global_
# The tuning sweep every learner gets (docs/results/log.md, "Fair tuning"): 2 x 2 = 4 configurations of
# its learning rate and its OU exploration noise, on the tuning seed 100 (Table 4 reports seeds 0-4), default reward and budget:
#   usv-train -m +experiment=tune_ddpg
#   python benchmarks/bench_tuning.py outputs/multirun/<that sweep's folder>
defaults:
  - override /algo: ddpg

seed: 100
hydra:
  sweeper:
    params:
      algo.actor_lr: 1e-3,3e-4
      algo.ou_sigma: 0.2,0.3
