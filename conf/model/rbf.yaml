# Unoptimized Gaussian RBF network (paper Eq. 12): k-means centres, Haykin width, ridge weights.
# ${default:} is the value written once in the class's signature.
_target_: ppps_bench.models.RBFNetwork
n_centers: ${default:}
centers: ${default:}
sigma: ${default:}
ridge: ${default:}
n_init: ${default:}
random_state: ${seed}
