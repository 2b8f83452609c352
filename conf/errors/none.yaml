# The nominal mechanism: every model must leave the pose error at ~0.
_target_: ppps_bench.cell.CellSpec
name: none
errors:
  _target_: ppps_bench.error_distributions.ErrorDistribution
  blocks: {}
tracker: null
compliance: null
