# @package _global_
# A baseline beyond the paper: kinematic_calibration.
# python -m ppps_bench +experiment=kinematic_calibration
defaults:
  - override /model: kinematic_calibration
name: kinematic_calibration
