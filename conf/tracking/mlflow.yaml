# MLflow tracking into an embedded SQLite store under the output folder; set uri to a server
# (http://host:5000) to share runs. The MLflow experiment is the experiment's name: one per
# experiment (+experiment=NAME sets name), so sweeps of different experiments never mix.
enabled: true
uri: sqlite:///${paths.mlflow_dir}/mlflow.db
artifact_location: ${paths.mlflow_dir}/artifacts
experiment_name: ${name}
telemetry: false   # MLflow's usage telemetry; true to send it
parent_per: null    # one parent run per value of this config path, e.g. cell.name
