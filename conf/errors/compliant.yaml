# tracker + columns sinking under a 150 t block: pose-dependent, non-geometric.
# compliance 4.29e-4 mm/kN: the sink alone costs as much along Eq. 20 as the geometric errors.
defaults:
  - tracker
  - _self_
name: compliant
compliance:
  _target_: ppps_bench.compliance.ColumnCompliance
  mass_t: 150.0
  compliance_mm_per_kN: 4.29e-4
  com_mm: [0.0, 0.0, 1500.0]
