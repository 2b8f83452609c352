# @package _global_
# A baseline beyond the paper: mlp.
# python -m ppps_bench +experiment=mlp
defaults:
  - override /model: mlp
name: mlp
