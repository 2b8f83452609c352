# Eq. 20, 600 poses; it exceeds Table 1's travel in y and z, so it runs with a warning.
_target_: ppps_bench.kinematics.TrajectorySpec
kind: paper_eq20
n: ${default:}
path: null        # a CSV of poses (x,y,z,alpha,beta,gamma) when kind is csv
fraction: ${default:}
limits: warn
