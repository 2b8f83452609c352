# Gaussian-process regression: anisotropic RBF (or Matern) kernel plus white noise.
_target_: ppps_bench.models.GPCompensator
kernel: rbf          # rbf | matern
nu: 2.5
multi_output: shared
noise_level: 1.0e-2   # initial white-noise level (standardized); 1e-6 starts in a local optimum
n_restarts_optimizer: 0
max_opt_iter: 100
random_state: ${seed}
