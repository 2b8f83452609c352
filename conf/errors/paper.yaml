# Static structural errors only (1 sigma tolerances times one global scale), DESIGN.md §3.
# scale 0.5764: the 20-seed mean uncompensated position error along Eq. 20 is the paper's
# 0.173 mm (experiments/calibrate_presets.py); never tuned per seed.
_target_: ppps_bench.cell.CellSpec
name: paper
errors:
  _target_: ppps_bench.error_distributions.ErrorDistribution
  scale: 0.5764
  blocks:
    dM: {kind: normal, scale: 0.1}     # base point position, mm
    Px: {kind: normal, scale: 0.05}    # joint length / zero errors, mm
    Py: {kind: normal, scale: 0.05}
    Pz: {kind: normal, scale: 0.05}
    dex: {kind: normal, scale: 5.0e-5} # guide direction errors, dimensionless (50 µm/m)
    dey: {kind: normal, scale: 5.0e-5}
    dez: {kind: normal, scale: 5.0e-5}
    dS: {kind: normal, scale: 0.1}     # spherical centre position, mm
  chains: {}
tracker: null
compliance: null
