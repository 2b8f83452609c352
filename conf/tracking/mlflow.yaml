# Embedded SQLite tracking store under the output path; set uri to a server to share runs.
enabled: true
uri: sqlite:///${paths.mlflow_dir}/mlflow.db
artifact_location: ${paths.mlflow_dir}/artifacts
experiment_name: ppps-bench
