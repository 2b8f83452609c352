# @package model.model
# Small settings of the guarded WOA-RBF for +experiment=smoke (as for woa_rbf).
n_centers: 8
population_size: 10
max_iter: 15
