# @package model
# Small settings of this model for +experiment=smoke.
max_opt_iter: 15
