# Eq. 20 with its translation scaled uniformly into 95% of the joint travel.
_target_: ppps_bench.kinematics.TrajectorySpec
kind: paper_eq20_feasible
n: ${default:}
path: null
fraction: ${default:}
limits: strict
