# Model-based kinematic calibration: least squares on the exact model, identifiable
# combinations only (SVD of the identification Jacobian); the mechanism is the nominal one.
# ${default:} is the value written once in the class's signature.
_target_: ppps_bench.models.KinematicCalibration
mechanism: ${mechanism}
rtol: ${default:}
max_nfev: ${default:}
tol: ${default:}
# optional terms beside the 72 structural errors, a list of distinct ones among
# registration (the tracker frame, 6 parameters), thermal (1/K per chain, reads temperature_c),
# compliance (mm/kN per column, reads mass_t com_x_mm com_y_mm com_z_mm); [] = geometry only
terms: ${default:}
# auto (tracker when the cell has a tracker with noise, else none) | none | tracker (whiten by
# the tracker's pose covariance: generalized least squares)
weighting: ${default:}
# the tracker that measured the training poses (weighting=tracker): the cell's; null for a cell
# without one (the paper cell, also the default of dataset=measured)
tracker: ${oc.select:cell.tracker,null}
# linear (Levenberg-Marquardt) | soft_l1 | huber (robust to gross shots, trust-region)
loss: ${default:}
# the robust loss's soft margin, > 0: mm of drive residual (noise sigmas with weighting=tracker)
f_scale: ${default:}
