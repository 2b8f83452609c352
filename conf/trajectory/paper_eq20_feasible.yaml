# Eq. 20 with its translation scaled uniformly into 95% of the joint travel.
_target_: ppps_bench.trajectories.TrajectorySpec
kind: paper_eq20_feasible
n: 600
path: null
fraction: 0.95
limits: strict
