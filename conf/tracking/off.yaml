# No tracking: nothing is logged to MLflow (the run still writes its outputs/ folder).
enabled: false
uri: null
artifact_location: null
experiment_name: ${name}
telemetry: false
parent_per: null    # one parent run per value of this config path, e.g. cell.name
