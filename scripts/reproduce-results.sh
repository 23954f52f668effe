#!/usr/bin/env bash
# Reruns every experiment behind docs/results.md and refreshes the figures in docs/figures/.
#   scripts/reproduce-results.sh [OUT_DIR]   (default: out/all; about 460 MB of CSV)
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-out/all}"
cargo run --release -q -p bridge -- simulate --all --out "$out"
figs=(
  "case1-paper/usv_error_log.svg"
  "case1-improved/usv_error_log.svg"
  "case1-improved/uav_error.svg"
  "case1-paper/estimates.svg"
  "case1-improved/trajectory_2d.svg"
  "case2-paper/uav_error.svg"
  "case3-paper/uav_force.svg"
  "sweep-paper-e5/uav_error.svg"
)
for f in "${figs[@]}"; do
  cp "$out/$f" "docs/figures/${f//\//-}"
done
echo "summary: $out/summary.md; figures: docs/figures/"
