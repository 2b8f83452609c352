# tracker + the columns sinking under a 150 t block: pose-dependent, not geometric. The
# compliance 4.29e-4 mm/kN makes the sink alone cost as much along Eq. 20 as the geometric
# errors (experiments/calibrate_presets.py).
defaults:
  - tracker
  - _self_
name: compliant
compliance:
  _target_: ppps_bench.simulation.ColumnCompliance
  compliance_mm_per_kN: 4.29e-4
  mass_t: ${default:}
  com_mm: ${default:}
