# @package hydra.launcher
# SLURM cluster jobs through Hydra's submitit launcher; share the Optuna study through a
# PostgreSQL storage URL and point tracking.uri at an MLflow server reachable from the nodes.
defaults:
  - submitit_slurm
timeout_min: 60
cpus_per_task: 2
mem_gb: 8
nodes: 1
tasks_per_node: 1
