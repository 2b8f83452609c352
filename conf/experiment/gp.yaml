# @package _global_
# Selects model=gp and names the run gp: python -m ppps_bench +experiment=gp
defaults:
  - override /model: gp
name: gp
