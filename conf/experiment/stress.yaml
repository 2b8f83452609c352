# @package _global_
# Claims with their range: the tracker cell under every combination of four stresses, each
# model as the paper commands it and behind the guard, seeds 0-1 (24 conditions x 2 seeds = 48
# worlds per model variant: ranges, not tests; 672 jobs), one MLflow parent run; then
# python -m ppps_bench.report --kind stress, which gives each model's ratio to the noise floor (median and range over the
# conditions) and its runs worse than uncompensated, guard off and on.
#   python -m ppps_bench +experiment=stress [hydra/launcher=local_parallel]
# The stresses are engineering assumptions around the presets, not measurements: structural
# errors x0.3 (a well-built positioner) to x5 (a worn or badly assembled one) of the paper's
# calibrated scale; tracker noise x2 (a tracker outside its spec, or air turbulence in a hall);
# 125 training poses (a short campaign) against the paper's 500; and the paper's Eq. 20 box,
# partly outside the drive travel, against the reachable workspace.
name: stress
progress: false
dataset:
  n: ${eval_sum:${dataset.n_train},100}  # the test split fixed at 100 poses
tracking:
  parent_per: cell.name
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      cell: tracker
      +workspace: reachable,paper_box
      cell.errors.multiplier: 0.3,1,5
      cell.tracker.noise_multiplier: 1,2
      dataset.n_train: 125,500
      model: woa_rbf,rbf,mlp,gp,linear,kinematic_calibration,hybrid
      guard: "'off',clip"
      seed: range(0,2)
