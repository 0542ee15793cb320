# usv-evaluate checkpoint=FILE [map=... episodes=20 out=e.json]: the greedy evaluation of a
# checkpoint on any map, with the config it was trained with and these overrides on top.
defaults:
  - config
  - evaluate_schema
  - _self_

hydra:
  run:
    dir: .
  output_subdir: null
  callbacks:
    mlflow:
      enabled: false  # no MLflow runs: a sweep of this app makes no parent run
  help:
    app_name: usv-evaluate
    header: |-
      usv-evaluate checkpoint=FILE: greedy episodes of a trained agent on its training map (or any
      map=..., env=...) and on held-out random maps, written as eval.json records.
