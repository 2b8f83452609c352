# paper + a laser tracker measuring 4 targets on the block corners (±15 µm + 6 µm/m MPE read as
# 2 sigma, 8 m away); ${default:} is the LaserTracker class's value (ppps_bench.simulation).
# Its world is the reachable workspace: poses and verification inside the drive travel and
# ball-hinge limits (the paper cell alone keeps Eq. 20 and its box, for faithfulness); every
# preset built on this one inherits it. A command-line dataset= or trajectory= still wins.
defaults:
  - paper
  - override /dataset@_global_.dataset: reachable_600
  - override /trajectory@_global_.trajectory: paper_eq20_feasible
  - _self_
name: tracker
tracker:
  _target_: ppps_bench.simulation.LaserTracker
  mpe_um: ${default:}          # each MPE term in [0, 1e5] µm (µm/m)
  mpe_um_per_m: ${default:}
  position_mm: ${default:}
  targets_mm: ${default:}
  nests_mm: ${default:}        # [] = perfectly registered; else K >= 3 non-collinear base points, mm
  gross_fraction: ${default:}  # share of shots in [0, 1]
  gross_mm: ${default:}        # size of a gross shot's displaced target, mm, in [0, 1e4]
  noise_multiplier: ${default:} # a stress factor on every sigma (+experiment=stress), in [0, 100]
