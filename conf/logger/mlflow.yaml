# Experiment tracking with MLflow in an embedded SQLite store, outputs/mlflow.db (artifacts in
# outputs/mlartifacts); tracking_uri=http://HOST:PORT for a server. Fields: usv_rl/tracking.py.
# View: mlflow ui --backend-store-uri sqlite:///$PWD/outputs/mlflow.db
