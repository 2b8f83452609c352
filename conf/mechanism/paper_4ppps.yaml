# The 4-PPPS posture adjustment mechanism of Shen et al. 2024: Table 1 geometry and limits,
# 3-2-1 actuation. ${default:} is the value written once in the Python class (Geometry, Limits,
# Actuation in ppps_bench.kinematics); override any key, e.g. mechanism.limits.travel_z=250.
_target_: ppps_bench.kinematics.Mechanism
geometry:
  _target_: ppps_bench.kinematics.Geometry
  L: ${default:}   # fixed platform along x, mm
  W: ${default:}   # fixed platform along y, mm
  l: ${default:}   # moving platform along x, mm
  w: ${default:}   # moving platform along y, mm
  H: ${default:}   # initial column height, mm
limits:
  _target_: ppps_bench.kinematics.Limits
  travel_x: ${default:}        # mm from home, every x joint
  travel_y: ${default:}
  travel_z: ${default:}
  ball_hinge_deg: ${default:}
  mode: ${default:}            # strict | warn | off
actuation:
  _target_: ppps_bench.kinematics.Actuation
  joints: ${default:}          # the six driven joints, [x1, y1, y2, z1, z2, z3]
