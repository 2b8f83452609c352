# @package _global_
# Selects model=mlp and names the run mlp: python -m ppps_bench +experiment=mlp
defaults:
  - override /model: mlp
name: mlp
