# The default job: the paper's DDPG on the paper's map (see README).
defaults:
  - config_schema
  - map: paper
  - env: kinematic
  - reward: shaped
  - algo: ddpg
  - logger: mlflow
  - budget: default
  - _self_

seed: 0
device: cpu
resume: null
run_dir: null

hydra:
  run:
    dir: outputs/runs/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: outputs/multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  callbacks:
    mlflow:
      _target_: usv_rl.tracking.MultirunMLflowCallback
