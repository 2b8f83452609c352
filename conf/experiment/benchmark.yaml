# @package _global_
# The benchmark: every model as the paper commands it (guard=off; the guard's own comparison is
# +experiment=stress), over seeds 0-19 (20 seeds: the smallest exact two-sided Wilcoxon p is
# 2/2^20 = 1.9e-6, so Holm over the declared family can reach alpha), one MLflow
# parent run per cell, on the cells of the reachable workspace (conf/cell/tracker.yaml): the
# tracker and compliant cells, one per shipyard error source (payload, thermal, registration,
# drives) and the headline shipyard cell that combines them. The paper's Eq. 20 box lies
# outside the drive travel: it stays in +experiment=paper_comparison. Then
# python -m ppps_bench.report --kind benchmark.
#   python -m ppps_bench +experiment=benchmark [hydra/launcher=local_parallel]
name: benchmark
progress: false
tracking:
  parent_per: cell.name
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      cell: tracker,compliant,payload,thermal,registration,drives,shipyard
      model: none,oracle,rbf,pso_rbf,woa_rbf,mlp,gp,linear,poly2,kinematic_calibration,hybrid,calibration_extended,hybrid_extended
      seed: range(0,20)
