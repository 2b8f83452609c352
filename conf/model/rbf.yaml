# Unoptimized Gaussian RBF network (paper Eq. 12): k-means centres, Haykin width, ridge weights.
_target_: ppps_bench.models.RBFNetwork
n_centers: 20
centers: kmeans
sigma: haykin
ridge: 1.0e-8
random_state: ${seed}
