# paper + laser-tracker noise on every measured pose (±15 µm + 6 µm/m MPE, 4 targets).
defaults:
  - paper
  - _self_
name: tracker
tracker:
  _target_: ppps_bench.tracker.LaserTracker
  mpe_um: 15.0
  mpe_um_per_m: 6.0
  position_mm: [-8000.0, 0.0, 1500.0]
  targets_mm:
    - [1341.0, -1990.0, 0.0]
    - [-1341.0, -1990.0, 0.0]
    - [-1341.0, 1990.0, 0.0]
    - [1341.0, 1990.0, 0.0]
