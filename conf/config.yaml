# usv-train: the paper's DDPG on the paper's map, shaped reward, the default budget (see README).
# Each group's defaults are its schema's (usv_rl/<module>.py); `usv-train --cfg job` prints all.
defaults:
  - config_schema
  - map: paper
  - env: kinematic
  - reward: shaped
  - algo: ddpg
  - logger: mlflow
  - budget: default
  - traffic: none
  - override hydra/job_logging: stdout  # no empty <app>.log in the run folder
  - _self_

hydra:
  run:  # the time and a random suffix: a folder no other run can have
    dir: outputs/runs/${now:%Y-%m-%d_%H-%M-%S}_${usv_rl.suffix:}
  sweep:
    dir: outputs/multirun/${now:%Y-%m-%d_%H-%M-%S}_${usv_rl.suffix:}
    subdir: ${hydra.job.num}
  callbacks:
    mlflow:
      _target_: usv_rl.tracking.MultirunMLflowCallback
  help:
    app_name: usv-train
    header: |-
      usv-train: train a learner on a map, tracked in MLflow; every setting below is a Hydra
      override, e.g. `usv-train algo=a2c map=harbor seed=1` or `usv-train -m seed=0,1,2`.
