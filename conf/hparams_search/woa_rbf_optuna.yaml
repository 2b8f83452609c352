# @package _global_
# Optuna sweep over the WOA-RBF hyper-parameters, maximizing the mean pose accuracy improvement.
# python -m ppps_bench -m +experiment=woa_rbf +hparams_search=woa_rbf_optuna
# choose the sampler: hydra/sweeper/sampler=woa | pso | tpe | cmaes | random
defaults:
  - override /hydra/sweeper: ppps_optuna
  - override /hydra/sweeper/sampler: tpe

optimized_metric: improvement/mean_pose_pct
progress: false

hydra:
  mode: MULTIRUN
  sweeper:
    direction: maximize
    # an RDB storage shares one study between processes and hosts; PostgreSQL for clusters:
    # storage: postgresql://user:password@host/db
    storage: sqlite:///${paths.log_dir}/optuna/${name}.db
    study_name: ${name}
    n_trials: 30
    n_jobs: 1
    params:
      model.n_centers: int(interval(5, 40))
      model.population_size: int(interval(10, 60))
      model.max_iter: int(interval(50, 500))
      model.ridge: tag(log, interval(1e-10, 1e-3))
