# @package _global_
# The paper's unoptimized RBF baseline on the paper preset.
# python -m ppps_bench +experiment=rbf
defaults:
  - override /model: rbf
name: rbf
