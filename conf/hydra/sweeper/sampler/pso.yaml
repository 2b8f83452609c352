# Our particle swarm optimizer as an Optuna sampler (ppps_bench.optim.PSOSampler).
_target_: ppps_bench.optim.PSOSampler
population_size: 6
max_iter: 5
seed: ${seed}
