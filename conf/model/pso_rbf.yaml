# RBF network whose centres and widths are searched by PSO (paper §6.2: 50 particles, 500
# iterations, threshold 1e-5); output weights solved by least squares for every candidate.
# ${default:} is the value written once in the class's signature.
_target_: ppps_bench.models.PSORBF
n_centers: ${default:}
width: ${default:}
fitness: ${default:}
validation_fraction: ${default:}
paper_literal: ${default:}
population_size: ${default:}
max_iter: ${default:}
tol: ${default:}
ridge: ${default:}
width_range: ${default:}
weight_bound: ${default:}
optimizer_options: ${default:}
random_state: ${seed}
