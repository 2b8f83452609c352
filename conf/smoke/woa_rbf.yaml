# @package model
# Small settings of this model for +experiment=smoke.
n_centers: 8
population_size: 10
max_iter: 15
