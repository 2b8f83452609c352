# The nominal mechanism, measured exactly: every model must leave the pose error at ~0.
_target_: ppps_bench.simulation.CellSpec
name: none
errors:
  _target_: ppps_bench.simulation.ErrorDistribution
  blocks: {}
  chains: {}
  scale: 1.0
tracker: null
compliance: null
