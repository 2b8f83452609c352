# @package hydra.launcher
# Local parallel jobs (separate processes) through Hydra's joblib launcher.
defaults:
  - joblib
n_jobs: 2
