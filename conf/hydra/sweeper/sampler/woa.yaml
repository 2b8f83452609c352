# Our whale optimization algorithm as an Optuna sampler (ppps_bench.optim.WOASampler).
# max_iter is the schedule length in generations: about n_trials / population_size.
_target_: ppps_bench.optim.WOASampler
population_size: 6
max_iter: 5
variant: ${default:}
seed: ${seed}
