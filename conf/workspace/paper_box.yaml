# @package _global_
# The paper's world on any cell: training poses in the box of Eq. 20 + 10% margin and the
# Eq. 20 verification trajectory, both partly outside the drive travel (they run with a
# warning). +workspace=paper_box, e.g. in +experiment=stress.
defaults:
  - override /dataset: paper_600
  - override /trajectory: paper_eq20
