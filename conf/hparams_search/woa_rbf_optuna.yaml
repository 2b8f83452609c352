# @package _global_
# Optuna search over the WOA-RBF hyper-parameters, minimizing the 5-fold cross-validated drive
# RMS on the measured training split (never the verification trajectory):
# python -m ppps_bench -m +experiment=woa_rbf +hparams_search=woa_rbf_optuna [hydra/sweeper/sampler=woa]
# samplers: hydra/sweeper/sampler=woa | pso | tpe | cmaes | random
defaults:
  - override /hydra/sweeper: ppps_optuna
  - override /hydra/sweeper/sampler: tpe

optimized_metric: validation/rmse_drive_mm
validation:
  folds: 5
progress: false

hydra:
  mode: MULTIRUN
  sweeper:
    direction: minimize
    # an RDB storage shares one study between processes and hosts (PostgreSQL for clusters:
    # hydra.sweeper.storage=postgresql://user@host/db, the password in ~/.pgpass or PGPASSWORD)
    storage: sqlite:///${paths.log_dir}/optuna/${name}.db
    study_name: ${name}
    n_trials: 30
    n_jobs: 1
    params:
      model.n_centers: int(interval(5, 40))
      model.population_size: int(interval(10, 60))
      model.max_iter: int(interval(50, 500))
      model.ridge: tag(log, interval(1e-10, 1e-3))
