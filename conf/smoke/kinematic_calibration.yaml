# @package model
# Small settings of this model for +experiment=smoke.
max_nfev: 20
