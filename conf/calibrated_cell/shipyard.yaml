# @package _global_
# The headline shipyard cell with the calibration it needs: the extended terms its data record
# (thermal, compliance), weighted, with a robust loss. +calibrated_cell=shipyard, e.g. in
# +experiment=design_curve.
defaults:
  - override /cell: shipyard
  - override /model: calibration_extended
