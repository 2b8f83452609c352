enabled: false
uri: null
artifact_location: null
experiment_name: ppps-bench
