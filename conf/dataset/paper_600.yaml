# Paper §6.1: 600 workspace poses, 500 train / 100 test, in the box of the paper's Eq. 20
# trajectory + 10% margin (never the configured verification trajectory: docs/design.md §9).
_target_: ppps_bench.simulation.DatasetSpec
n: ${default:}
n_train: ${default:}
sampler: ${default:}   # uniform | lhs
input: ${default:}     # measured (docs/design.md §5) | ideal (the paper's literal variant)
margin: ${default:}    # share of the trajectory's range added on each side, in [0, 10]
box: ${default:}       # paper_eq20 | paper_eq20_feasible | workspace | [[x, y, z, a, b, g low], [... high]] mm / deg
limits: ${default:}    # strict | warn | off
region: ${default:}    # box | reachable (only the poses inside the drive travel and hinge limits)
design: ${default:}     # uniform | d_optimal | a_optimal | e_optimal | i_optimal | o5 (region: reachable)
candidates: ${default:} # reachable candidate poses a design chooses from
shots: ${default:}      # each training pose measured this many times; n_train counts shots
design_seed: ${default:} # the design's own fixed seed: one plan for every experiment seed
candidates_path: ${default:} # a CSV of your candidate poses (x,y,z,alpha,beta,gamma) for a design
