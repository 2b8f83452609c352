# `python -m ppps_bench --help`
app_name: ppps-bench
header: |
  ppps-bench: pose-error compensation of the 4-PPPS posture adjustment mechanism
  (Shen et al. 2024). One run simulates a cell, measures a dataset, fits a model, compensates
  the verification trajectory and logs everything to MLflow; -m runs sweeps.

    python -m ppps_bench +experiment=woa_rbf                      # the paper's model
    python -m ppps_bench +experiment=smoke model=mlp              # any model in seconds
    python -m ppps_bench -m +experiment=woa_rbf 'seed=range(10)'  # a seed sweep
    python -m ppps_bench -m +experiment=woa_rbf +hparams_search=woa_rbf_optuna hydra/sweeper/sampler=woa
footer: |
  Print the composed config: --cfg job (add --resolve for values). Hydra's own flags: --hydra-help.
  Shell completion: eval "$$(ppps-bench -sc install=bash)". Docs: README.md of the project.
template: |
  ${hydra.help.header}
  == Config groups (group=option) ==
  $APP_CONFIG_GROUPS

  == Sweeps, samplers and launchers (hydra/<group>=option) ==
  $HYDRA_CONFIG_GROUPS

  == Flags ==
  $FLAGS_HELP

  ${hydra.help.footer}
