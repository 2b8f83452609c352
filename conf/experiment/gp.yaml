# @package _global_
# A baseline beyond the paper: gp.
# python -m ppps_bench +experiment=gp
defaults:
  - override /model: gp
name: gp
