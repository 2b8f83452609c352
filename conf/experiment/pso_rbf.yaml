# @package _global_
# The paper's PSO-RBF compensation (§5.2, §6): population 50, 500 iterations, threshold 1e-5.
# python -m ppps_bench +experiment=pso_rbf
defaults:
  - override /model: pso_rbf
name: pso_rbf
