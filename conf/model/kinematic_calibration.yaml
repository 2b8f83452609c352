# Model-based kinematic calibration: Levenberg-Marquardt on the exact model, identifiable
# combinations only (SVD of the identification Jacobian); the mechanism is the nominal one.
_target_: ppps_bench.models.KinematicCalibration
mechanism: ${mechanism}
rtol: 1.0e-8
max_nfev: 100
