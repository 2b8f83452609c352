# The 4-PPPS posture adjustment mechanism of Shen et al. 2024, Table 1, 3-2-1 actuation.
_target_: ppps_bench.mechanism.Mechanism
geometry:
  _target_: ppps_bench.mechanism.Geometry
  L: 4682.0   # fixed platform along x, mm
  W: 5960.0   # fixed platform along y, mm
  l: 2682.0   # moving platform along x, mm
  w: 3980.0   # moving platform along y, mm
  H: 1055.0   # initial column height, mm
limits:
  _target_: ppps_bench.mechanism.Limits
  travel_x: 300.0
  travel_y: 300.0
  travel_z: 200.0
  ball_hinge_deg: 5.0
  mode: strict
actuation:
  _target_: ppps_bench.mechanism.Actuation
  joints: [x1, y1, y2, z1, z2, z3]
