# Paper §6.1: 600 workspace poses, 500 train / 100 test, in the trajectory's box + 10% margin.
_target_: ppps_bench.simulation.DatasetSpec
n: ${default:}
n_train: ${default:}
sampler: ${default:}   # uniform | lhs
input: ${default:}     # measured (DESIGN.md §5) | ideal (the paper's literal variant)
margin: ${default:}
box: ${default:}       # or [[x, y, z, a, b, g low], [... high]] in mm / deg
limits: ${default:}    # strict | warn | off
