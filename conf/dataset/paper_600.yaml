# Paper §6.1: 600 workspace poses, 500 train / 100 test, in the trajectory's box + 10% margin.
_target_: ppps_bench.datasets.DatasetSpec
n: 600
n_train: 500
sampler: uniform     # uniform | lhs
input: measured      # measured (DESIGN.md §5) | ideal (the paper's literal variant)
margin: 0.1
box: null            # or [[x, y, z, a, b, g low], [... high]] in mm / deg
limits: warn
