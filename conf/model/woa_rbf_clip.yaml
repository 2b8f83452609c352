# WOA-RBF (conf/model/woa_rbf.yaml) behind the extrapolation guard in clip mode: each drive
# correction bounded by the training targets' range +- 10 %.
defaults:
  - woa_rbf@model
  - _self_
_target_: ppps_bench.models.guard.Guard
mode: clip
margin: 0.1
