# @package _global_
# The paper's WOA-RBF compensation (§5.2, §6): population 50, 500 iterations, threshold 1e-5.
# python -m ppps_bench +experiment=woa_rbf
defaults:
  - override /model: woa_rbf
name: woa_rbf
