# usv-plan [planner=astar|theta_star|shortest_path map=... episodes=1 out=... picture=...]:
# plan a path, sail it with the line-of-sight follower, score it like the learners.
defaults:
  - config
  - plan_schema
  - planner: astar
  - _self_

hydra:
  run:
    dir: .
  output_subdir: null
  callbacks:
    mlflow:
      enabled: false  # no MLflow runs: a sweep of this app makes no parent run
  help:
    app_name: usv-plan
    header: |-
      usv-plan: plan with A*, Theta* or the exact shortest path (planner=...), sail the plan in the
      env with the LOS follower and write the scored record (JSON) and a picture.
