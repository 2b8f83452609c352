#!/usr/bin/env bash
# Reproduce Shen et al. 2024 end to end: the paper_comparison multirun (RBF, PSO-RBF, WOA-RBF,
# no compensation) over >= 10 seeds on the `paper` and `tracker` error presets, then the report
# in reports/<name>/ (python -m ppps_bench.report). Prints its wall time at the end.
#
#   experiments/reproduce_paper.sh                  # full scale: 10 seeds, paper settings
#   experiments/reproduce_paper.sh --quick          # development: 3 seeds, 20 iterations,
#   QUICK=1 experiments/reproduce_paper.sh          #   population 10, report paper_reproduction_quick
#   experiments/reproduce_paper.sh --report-only    # rebuild the report from the runs already logged
#   experiments/reproduce_paper.sh -- dataset.n=300 # anything after -- goes to both multiruns
#
# Environment: SEEDS (number of seeds, default 10 / quick 3), REPORT_NAME, JOBS (>1: run that
# many jobs in parallel with the joblib launcher), PYTHON (default python).
# Quick runs are tagged experiment=paper_comparison_quick so they never mix with full-scale runs
# in the same MLflow store.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
PYTHON="${PYTHON:-python}"
QUICK="${QUICK:-0}"
REPORT_ONLY=0
EXTRA=()
while [[ $# -gt 0 ]]; do
    case "$1" in
        --quick) QUICK=1 ;;
        --report-only) REPORT_ONLY=1 ;;
        --) shift; EXTRA=("$@"); break ;;
        -h|--help) sed -n '2,16p' "$0"; exit 0 ;;
        *) echo "unknown argument: $1 (see --help)" >&2; exit 2 ;;
    esac
    shift
done

if [[ "$QUICK" == 1 ]]; then
    SEEDS="${SEEDS:-3}"
    RUN_NAME=paper_comparison_quick
    REPORT_NAME="${REPORT_NAME:-paper_reproduction_quick}"
    FAST=(model.max_iter=20 model.population_size=10)
else
    SEEDS="${SEEDS:-10}"
    RUN_NAME=paper_comparison
    REPORT_NAME="${REPORT_NAME:-paper_reproduction}"
    FAST=()
fi
LAUNCHER=()
if [[ "${JOBS:-1}" -gt 1 ]]; then
    LAUNCHER=(hydra/launcher=local_parallel "hydra.launcher.n_jobs=${JOBS}")
fi

# the store the CLI writes to (paths.root_dir = PPPS_BENCH_ROOT or this checkout)
STORE="sqlite:///${PPPS_BENCH_ROOT:-$ROOT}/outputs/mlflow/mlflow.db"

start=$(date +%s)
cd "$ROOT"
# one multirun of the paper_comparison experiment ("$@": extra overrides)
comparison() {
    "$PYTHON" -m ppps_bench -m +experiment=paper_comparison "errors=${preset}" \
        "name=${RUN_NAME}" "seed=range(0,${SEEDS})" \
        ${LAUNCHER[@]+"${LAUNCHER[@]}"} "$@" ${EXTRA[@]+"${EXTRA[@]}"}
}
if [[ "$REPORT_ONLY" == 0 ]]; then
    for preset in paper tracker; do
        echo "== paper_comparison on preset ${preset}: ${SEEDS} seeds (name=${RUN_NAME})"
        if [[ "$QUICK" == 1 ]]; then
            # the optimizer keys exist only in the PSO/WOA configs: two sweeps, same tags
            comparison model=pso_rbf,woa_rbf "${FAST[@]}"
            comparison model=rbf,none
        else
            comparison
        fi
    done
fi
echo "== report reports/${REPORT_NAME}"
"$PYTHON" -m ppps_bench.report --tracking-uri "$STORE" --run-experiment "$RUN_NAME" --errors paper tracker \
    --name "$REPORT_NAME" --out "$ROOT/reports"
elapsed=$(( $(date +%s) - start ))
printf 'wall time: %dm %02ds (%d s)\n' $((elapsed / 60)) $((elapsed % 60)) "$elapsed"
