# Gaussian-process regression: anisotropic RBF (or Matern) kernel plus white noise.
# ${default:} is the value written once in the class's signature.
_target_: ppps_bench.models.GPCompensator
kernel: ${default:}
nu: ${default:}
multi_output: ${default:}
length_scale_bounds: ${default:}
noise_level: ${default:}
noise_bounds: ${default:}
n_restarts_optimizer: ${default:}
max_opt_iter: ${default:}
max_hyper_samples: ${default:}
random_state: ${seed}
