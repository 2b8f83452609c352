# @package _global_
# Selects model=kinematic_calibration and names the run kinematic_calibration: python -m ppps_bench +experiment=kinematic_calibration
defaults:
  - override /model: kinematic_calibration
name: kinematic_calibration
