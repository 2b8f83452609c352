# Model-based kinematic calibration: Levenberg-Marquardt on the exact model, identifiable
# combinations only (SVD of the identification Jacobian); the mechanism is the nominal one.
# ${default:} is the value written once in the class's signature.
_target_: ppps_bench.models.KinematicCalibration
mechanism: ${mechanism}
rtol: ${default:}
max_nfev: ${default:}
tol: ${default:}
