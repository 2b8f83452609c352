# @package _global_
# Selects model=rbf and names the run rbf: python -m ppps_bench +experiment=rbf
defaults:
  - override /model: rbf
name: rbf
