# @package model
# Small settings of this model for +experiment=smoke.
n_centers: 8
