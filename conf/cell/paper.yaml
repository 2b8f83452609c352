# Static structural errors only (docs/design.md §3, §10): normal 1-sigma tolerances times one
# global scale. The scale 0.5764 makes the mean uncompensated position error along Eq. 20 over
# seeds 0-19 equal the paper's 0.173 mm (experiments/calibrate_presets.py); never tuned per seed.
_target_: ppps_bench.simulation.CellSpec
name: paper
errors:
  _target_: ppps_bench.simulation.ErrorDistribution
  scale: 0.5764                       # in [0, 1000]; scale x any block scale <= 1000 mm
  multiplier: 1.0                     # a stress factor on scale (+experiment=stress), in [0, 1000]
  blocks:
    dM: {kind: normal, scale: 0.1}     # base point position, mm
    Px: {kind: normal, scale: 0.05}    # joint length / zero errors, mm
    Py: {kind: normal, scale: 0.05}
    Pz: {kind: normal, scale: 0.05}
    dex: {kind: normal, scale: 5.0e-5} # guide direction errors, dimensionless (50 µm/m)
    dey: {kind: normal, scale: 5.0e-5}
    dez: {kind: normal, scale: 5.0e-5}
    dS: {kind: normal, scale: 0.1}     # spherical centre position, mm
  chains: {}                           # per-chain overrides, e.g. {2: {dS: {kind: fixed, scale: 0.2}}}
tracker: null
compliance: null
