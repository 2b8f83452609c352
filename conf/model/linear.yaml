# Plain linear regression: polynomial degree 1, no ridge (the simplest baseline).
_target_: ppps_bench.models.PolynomialRidge
degree: 1
alpha: 0.0
