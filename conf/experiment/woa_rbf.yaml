# @package _global_
# Selects model=woa_rbf and names the run woa_rbf: python -m ppps_bench +experiment=woa_rbf
defaults:
  - override /model: woa_rbf
name: woa_rbf
