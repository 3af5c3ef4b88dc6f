#!/usr/bin/env bash
# The main job: a biaxial test to failure, with results and plots.
#
#   scripts/run.sh [--n N] [--seed S] [--out DIR]
#
# Builds the engine, prepares a packing of N disks (model.md sec. 4), loads
# the y walls linearly (sec. 5) until failure plus a margin, and writes into
# DIR (default out/run_N<n>_s<seed>): summary.json, timeseries.csv,
# final_packing.json and PNG plots. Sets up the Python plotting environment
# (.venv-ros, shared with the ROS 2 tests) when missing.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
N=16 SEED=1 OUT=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --n) N="$2"; shift 2 ;;
    --seed) SEED="$2"; shift 2 ;;
    --out) OUT="$2"; shift 2 ;;
    -h|--help) sed -n '2,11p' "$0"; exit 0 ;;
    *) echo "run.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
OUT="${OUT:-$ROOT/out/run_N${N}_s${SEED}}"
cd "$ROOT"
bash scripts/setup_ros.sh
cargo build --release -p granular-dem
mkdir -p "$OUT"
echo "[run] N=$N seed=$SEED -> $OUT" >&2
target/release/dem run --n "$N" --seed "$SEED" --out "$OUT"
"$ROOT/.venv-ros/bin/python" scripts/plot_run.py "$OUT"
echo "[run] wrote $(cd "$OUT" && ls | tr '\n' ' ')" >&2
