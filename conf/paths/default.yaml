# Every path hangs off root_dir, so no result depends on the working directory.
# root_dir: PPPS_BENCH_ROOT if set, else the project checkout (where pyproject.toml is).
root_dir: ${oc.env:PPPS_BENCH_ROOT,${ppps_root:}}
log_dir: ${paths.root_dir}/outputs
cache_dir: ${paths.root_dir}/data/cache
mlflow_dir: ${paths.log_dir}/mlflow
output_dir: ${hydra:runtime.output_dir}
