# @package model
# Small settings of this model for +experiment=smoke.
calibration:
  max_nfev: 20
residual:
  max_opt_iter: 15
