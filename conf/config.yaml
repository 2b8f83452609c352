# ppps-bench root config. Compose with +experiment=NAME (conf/experiment/), override any key.
defaults:
  - _self_
  - paths: default
  - mechanism: paper_4ppps
  - errors: paper
  - dataset: paper_600
  - trajectory: paper_eq20
  - model: woa_rbf
  - tracking: mlflow
  - override hydra/hydra_logging: disabled
  - override hydra/job_logging: disabled

# experiment identity: name of the MLflow experiment and of the output folder
name: default
# one seed drives every random stream: structural errors, poses, split, tracker, model
seed: 0
# value returned to Hydra sweepers (Optuna maximizes or minimizes it)
optimized_metric: improvement/mean_pose_pct
# extra MLflow tags, e.g. tags='{purpose: smoke}'
tags: {}
# show the fit progress bar (disable for quiet multiruns)
progress: true

hydra:
  run:
    dir: ${paths.log_dir}/runs/${name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: ${paths.log_dir}/multiruns/${name}/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
  callbacks:
    mlflow_sweep:
      _target_: ppps_bench.tracking.MlflowSweepCallback
