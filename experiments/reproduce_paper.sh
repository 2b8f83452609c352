#!/usr/bin/env bash
# Reproduce Shen et al. 2024 end to end: the paper_comparison multirun (RBF, PSO-RBF, WOA-RBF,
# no compensation) over seeds 0-9 on the `paper` and `tracker` cells (one MLflow parent per
# cell), then the report of exactly that sweep in reports/<name>/. Prints its wall time.
#
#   experiments/reproduce_paper.sh                  # full scale: 10 seeds, paper settings
#   experiments/reproduce_paper.sh --quick          # development: 3 seeds, small models,
#   QUICK=1 experiments/reproduce_paper.sh          #   report paper_reproduction_quick
#   experiments/reproduce_paper.sh -- hydra/launcher=local_parallel   # extra overrides
#
# Environment: SEEDS (number of seeds; full scale only), REPORT_NAME, PYTHON (default python).
# Quick runs are their own experiment (paper_comparison_quick), so they never mix with
# full-scale runs in the same MLflow store; the report picks this invocation's sweep by id.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
PYTHON="${PYTHON:-python}"
QUICK="${QUICK:-0}"
EXTRA=()
while [[ $# -gt 0 ]]; do
    case "$1" in
        --quick) QUICK=1 ;;
        --) shift; EXTRA=("$@"); break ;;
        -h|--help) sed -n '2,14p' "$0"; exit 0 ;;
        *) echo "unknown argument: $1 (see --help)" >&2; exit 2 ;;
    esac
    shift
done

if [[ "$QUICK" == 1 ]]; then
    EXPERIMENT=paper_comparison_quick
    REPORT_NAME="${REPORT_NAME:-paper_reproduction_quick}"
    SEED_ARGS=()
else
    EXPERIMENT=paper_comparison
    REPORT_NAME="${REPORT_NAME:-paper_reproduction}"
    SEED_ARGS=("seed=range(0,${SEEDS:-10})")
fi

start=$(date +%s)
cd "$ROOT"
log=$(mktemp)
trap 'rm -f "$log"' EXIT
echo "== ${EXPERIMENT} on the paper and tracker cells"
"$PYTHON" -m ppps_bench -m "+experiment=${EXPERIMENT}" "cell=paper,tracker" \
    tracking.parent_per=cell.name ${SEED_ARGS[@]+"${SEED_ARGS[@]}"} \
    ${EXTRA[@]+"${EXTRA[@]}"} | tee "$log"
sweep_dir=$(sed -n 's/^multirun .* in \(.*\)$/\1/p' "$log" | head -n 1)
sweep_id=$(basename "$sweep_dir")
echo "== report reports/${REPORT_NAME} of sweep ${sweep_id}"
"$PYTHON" -m ppps_bench.report --kind paper --experiment "$EXPERIMENT" --sweep "$sweep_id" \
    --cells paper tracker --out "$ROOT/reports" --name "$REPORT_NAME"
elapsed=$(( $(date +%s) - start ))
printf 'wall time: %dm %02ds (%d s)\n' $((elapsed / 60)) $((elapsed % 60)) "$elapsed"
