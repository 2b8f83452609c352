# @package _global_
# All paper models x seeds in one multirun (nested MLflow runs under one parent):
# python -m ppps_bench +experiment=paper_comparison
# python -m ppps_bench -m +experiment=paper_comparison errors=tracker 'seed=range(0,20)'
name: paper_comparison
progress: false
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      model: rbf,pso_rbf,woa_rbf,none
      seed: range(0,10)
