# @package _global_
# How many measurements, and which: budgets of 30 to 1000 shots (one shot per pose), every
# design of dataset.design, on the tracker cell and the headline shipyard cell, each with the
# calibration it needs (conf/calibrated_cell), seeds 0-9, the test split fixed at 100 poses,
# one MLflow parent run per cell. A design is one plan for every seed (dataset.design_seed),
# computed once and cached; the seeds vary the cell and the noise. Then
# python -m ppps_bench.report --kind benchmark --design-curve-experiment design_curve.
#   python -m ppps_bench +experiment=design_curve [hydra/launcher=local_parallel]
name: design_curve
progress: false
dataset:
  n: ${eval_sum:${dataset.n_train},100}
tracking:
  parent_per: cell.name
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      +calibrated_cell: tracker,shipyard
      seed: range(0,10)
      dataset.n_train: 30,60,125,250,500,1000
      dataset.design: uniform,d_optimal,a_optimal,e_optimal,i_optimal,o5
