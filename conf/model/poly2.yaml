# Polynomial ridge regression of degree 2.
# ${default:} is the value written once in the class's signature.
_target_: ppps_bench.models.PolynomialRidge
degree: 2
alpha: ${default:}
