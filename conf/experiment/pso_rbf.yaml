# @package _global_
# Selects model=pso_rbf and names the run pso_rbf: python -m ppps_bench +experiment=pso_rbf
defaults:
  - override /model: pso_rbf
name: pso_rbf
