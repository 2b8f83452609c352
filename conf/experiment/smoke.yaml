# @package _global_
# The whole pipeline in a few seconds (used by CI): small dataset, short WOA, short trajectory.
# python -m ppps_bench +experiment=smoke
defaults:
  - override /errors: tracker
  - override /model: woa_rbf
name: smoke
dataset:
  n: 120
  n_train: 100
trajectory:
  n: 100
model:
  n_centers: 8
  population_size: 10
  max_iter: 15
progress: false
