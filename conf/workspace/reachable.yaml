# @package _global_
# The reachable workspace on any cell (the tracker cell's and its descendants' own world):
# training poses inside the drive travel and ball-hinge limits, and Eq. 20 scaled into the
# travel. +workspace=reachable, e.g. in +experiment=stress.
defaults:
  - override /dataset: reachable_600
  - override /trajectory: paper_eq20_feasible
