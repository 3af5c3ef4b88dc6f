#!/usr/bin/env bash
# Many seeds of one configuration, and their aggregate table.
#
#   scripts/ensemble.sh CONFIG --seeds A..B [--jobs J] [--out DIR] [run.sh options...]
#
#   CONFIG   ROS 2 params file, as for scripts/run.sh
#   --seeds  inclusive seed range A..B (e.g. 1..26)
#   --jobs   runs at a time (default 1); each run.sh takes a ROS_DOMAIN_ID
#            and a namespace of its own, so parallel runs do not hear each other
#   --out    ensemble folder (default out/<config name>_ensemble)
#   any other option (--margin, --timeout, -p NODE.PARAM:=VALUE) goes to every run.sh
#
# Writes DIR/s<seed>/ (each run's files, see run.sh), DIR/s<seed>.log (its
# terminal output), and from scripts/ensemble_table.py: runs.csv (one row per
# seed), ensemble.csv and ensemble.md (f_fail/f0, beta_ekin, packing fraction,
# H at t = 0 and minimum: mean and sd; trigger counts), ensemble_*.png, and
# wall_time.txt (the ensemble's wall time). A failed run is listed with its
# exit status and left out of the means.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
CONFIG="" SEEDS="" JOBS=1 OUT="" PASS=()
die() { echo "ensemble.sh: $*" >&2; exit 2; }
while [[ $# -gt 0 ]]; do
  case "$1" in
    --seeds) [[ $# -ge 2 ]] || die "--seeds needs A..B"; SEEDS="$2"; shift 2 ;;
    --jobs) [[ $# -ge 2 ]] || die "--jobs needs a value"; JOBS="$2"; shift 2 ;;
    --out) [[ $# -ge 2 ]] || die "--out needs a value"; OUT="$2"; shift 2 ;;
    --margin|--timeout|-p|--param)
      [[ $# -ge 2 ]] || die "$1 needs a value"; PASS+=("$1" "$2"); shift 2 ;;
    -h|--help) sed -n '2,20p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    -*) die "unknown option '$1' (see --help)" ;;
    *) [[ -z "$CONFIG" ]] || die "more than one CONFIG ('$CONFIG', '$1')"; CONFIG="$1"; shift ;;
  esac
done
[[ -n "$CONFIG" && -f "$CONFIG" ]] || die "give an existing CONFIG (got '${CONFIG}')"
[[ "$SEEDS" =~ ^([0-9]+)\.\.([0-9]+)$ ]] || die "--seeds must be A..B, got '$SEEDS'"
A="${BASH_REMATCH[1]}" B="${BASH_REMATCH[2]}"
(( A <= B )) || die "--seeds: $A > $B"
[[ "$JOBS" =~ ^[1-9][0-9]*$ ]] || die "--jobs must be a positive integer, got '$JOBS'"
CONFIG="$(cd "$(dirname "$CONFIG")" && pwd)/$(basename "$CONFIG")"
NAME="$(basename "$CONFIG" .yaml)"
OUT="${OUT:-$ROOT/out/${NAME}_ensemble}"
mkdir -p "$OUT"
OUT="$(cd "$OUT" && pwd)"
cd "$ROOT"

# Build and set up once, not in every run at the same time.
bash scripts/setup_ros.sh
cargo build --release --workspace --bins

started=$SECONDS
echo "[ensemble] $NAME seeds $A..$B, $JOBS at a time -> $OUT" >&2
export ROOT CONFIG OUT
export PASS_ARGS="${PASS[*]:-}"
# Each run gets its own domain (run.sh picks a free one when ROS_DOMAIN_ID is unset).
seq "$A" "$B" | xargs -P "$JOBS" -I{} env -u ROS_DOMAIN_ID bash -c '
  s={}
  # shellcheck disable=SC2086
  if bash "$ROOT/scripts/run.sh" "$CONFIG" --seed "$s" --out "$OUT/s$s" $PASS_ARGS >"$OUT/s$s.log" 2>&1; then
    echo "[ensemble] seed $s done" >&2
  else
    rc=$?; echo "$rc" >"$OUT/s$s/exit_status"; echo "[ensemble] seed $s FAILED (status $rc, see $OUT/s$s.log)" >&2
  fi
  true'
wall=$((SECONDS - started))
echo "$wall" >"$OUT/wall_time.txt"
echo "[ensemble] $((B - A + 1)) runs in $wall s" >&2
"$ROOT/.venv-ros/bin/python" scripts/ensemble_table.py "$OUT" --seeds "$A..$B" --wall-time "$wall"
