# RBF network whose centres and widths are tuned by PSO (paper §6.2: 50 particles, 500 iterations,
# threshold 1e-5); output weights solved by least squares for every candidate.
_target_: ppps_bench.models.PSORBF
n_centers: 20
width: per_unit
fitness: train
validation_fraction: 0.2
paper_literal: false
population_size: 50
max_iter: 500
tol: 1.0e-5
ridge: 1.0e-8
random_state: ${seed}
