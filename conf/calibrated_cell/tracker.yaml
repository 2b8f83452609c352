# @package _global_
# The tracker cell with the calibration it needs: geometry only (its only error source), weighted
# by the tracker's noise. +calibrated_cell=tracker, e.g. in +experiment=design_curve.
defaults:
  - override /cell: tracker
  - override /model: kinematic_calibration
