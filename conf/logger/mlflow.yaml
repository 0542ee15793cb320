# Experiment tracking with MLflow (schema: usv_rl.tracking.LoggerConfig).
# tracking_uri null -> embedded SQLite store, sqlite:///<abs store_dir>/mlflow.db
# View: mlflow ui --backend-store-uri sqlite:///$PWD/outputs/mlflow.db
defaults:
  - schema
  - _self_

backend: mlflow
experiment: usv-rl
tracking_uri: null
store_dir: outputs
artifact_dir: null
run_name: null
log_every: 1
