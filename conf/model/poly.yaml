# Polynomial ridge regression; degree 1 is plain linear regression, the simplest baseline.
_target_: ppps_bench.models.PolynomialRidge
degree: 2
alpha: 1.0e-6
