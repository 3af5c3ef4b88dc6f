#!/usr/bin/env bash
# Benchmark: the engine (granular-dem, `dem bench`) against LAMMPS
# (pair_style gran/hooke/history), ns per particle-step, on the SAME packings,
# 2D disks and 3D spheres.
#
# Usage (from anywhere in the repository):
#   scripts/bench.sh [--seconds S] [--repeat R] [--lammps-65536] [--no-65536]
#                    [--sizes "1024 4096"] [--prepare-max N] [--t-start T]
#                    [--dim3-sizes "1100 4352"] [--prepare-max-3d N]
#                    [--t-start-3d T] [--no-3d] [--no-2d]
#
# 2D: for N = 1024, 4096, 16384 (and 65536 for the engine; --lammps-65536 runs
# LAMMPS there too):
#   1. the packing, cached in out/bench/ (gitignored): `dem prepare --n N
#      --seed 1` (the full protocol, t from -50) for N <= PREPARE_MAX
#      (default 256, ~2.5 min; the protocol costs ~N^1.5: ~20 min at 1024,
#      hours at 16384); larger N are k x k tiles of the prepared one with
#      lengths scaled by 1/k (scripts/lammps/tile_packing.py: same box, same
#      stress, same overlaps relative to the radii, dt and gamma recomputed;
#      only the seams differ; every other copy mirrored, then `dem settle
#      --time 0.02`, as in 3D below: plain copies are not at rest).
#      --prepare-max N and --t-start T change that (e.g. --prepare-max 1024
#      --t-start -5: a shorter protocol at 1024);
#   2. `dem bench` at 1 and 2 threads (mu from the file, walls pushed with f0),
#      and two 1-thread copies at once, one pinned to each core: how fast
#      each core runs while the other is busy too, so the best speedup two
#      threads could get on this host at this time (on a shared VM the host
#      slows both vCPUs when both run: 8-17 % seen here). The table quotes
#      the 2-thread speedup against that ceiling;
#   3. the same packing as a LAMMPS data file, LAMMPS serial (1 process) and,
#      when LAMMPS is an MPI build and mpirun exists, 2 MPI ranks; LAMMPS's own
#      "Loop time of X on P procs for K steps" gives the time
#      (scripts/lammps/bench_lammps.py, scripts/lammps/in.bench.lmp).
# 3D (--no-3d skips it): N = 1100 and 4352 spheres (--dim3-sizes), the same
# three steps with `dem prepare --dim 3`, cached as out/bench/packing3d_nN.json:
#   N <= PREPARE_MAX_3D (default 1100) is prepared directly with a SHORT
#   protocol, t from T_START_3D = -5 (global drag -5..-4, then drag on the
#   grains without contacts until 0): ~1.7e6 steps, minutes at N = 1100,
#   where the full protocol (t from -50) takes ~2 h. A benchmark only needs a
#   dense packing loaded by the walls: after 5 time units the walls have
#   compressed the gas into a jammed packing (packing fraction and
#   coordination printed in the .prepare.log next to the file), not the
#   relaxed state of a full preparation. Larger N are k x k x k tiles of a
#   prepared N0 = N / k^3 (4352 = 8 x 544; tile_packing.py: lengths / k,
#   f0 x k so the walls balance the grains' push, dt and gamma recomputed,
#   every other copy mirrored so that the seams hold), then `dem settle
#   --time 0.005` (~3600 steps at 4352: the seams' contacts, which replace
#   the walls, relax elastically; log in packing3d_nN.json.settle.log).
#   Same LAMMPS input with `dimension 3`, spheres, six fixed frictionless
#   walls (x, y and z planes).
# Same N, kn, kt, mu, dt, number of steps, neighbour skin (0.3 r_max, the
# engine's default skin_factor) in both codes. LAMMPS's damping is
# mass-scaled (F = m_eff gamma v): we pass gamma_engine / <m_eff>, the mean
# effective mass over the packing's contacts, so the typical damping force is
# the same (it does not change the cost). LAMMPS's walls are fixed
# (frictionless fix wall/gran), the engine's move under f0: O(N^0.5) work.
#
# Steps: one short calibration run of each code, then K steps so that the
# fastest configuration takes about S seconds (default 2.5) -- the slowest is
# then longer; K is capped so that no run exceeds ~12 s. Each measurement is
# the best of R runs (default 2; the engine's three kinds interleaved in each
# round): the machine is shared, other jobs only ever
# make a run slower. The load average is printed: figures taken under load
# are not comparable. Prints figures only, no pass/fail. Both codes report
# the touching grain pairs at the first and last timed step and the grains'
# kinetic energy at the end (table after the timings): the same count at
# the start says they read the same packing; the end values that neither
# blew up (LAMMPS's walls are fixed, the engine's pushed: they need not agree
# exactly). A warning is printed if the start counts differ.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
cd "$ROOT"

SECONDS_TARGET=2.5
REPEAT=2
SIZES="1024 4096 16384 65536"
LAMMPS_65536=0
PREPARE_MAX=256
T_START=-50
SIZES_3D="1100 4352"
PREPARE_MAX_3D=1100
T_START_3D=-5
SETTLE_2D=0.02
SETTLE_3D=0.005
while [ $# -gt 0 ]; do
    case "$1" in
        --seconds) SECONDS_TARGET="$2"; shift 2 ;;
        --repeat) REPEAT="$2"; shift 2 ;;
        --lammps-65536) LAMMPS_65536=1; shift ;;
        --no-65536) SIZES="${SIZES/ 65536/}"; shift ;;
        --sizes) SIZES="$2"; shift 2 ;;
        --prepare-max) PREPARE_MAX="$2"; shift 2 ;;
        --t-start) T_START="$2"; shift 2 ;;
        --dim3-sizes) SIZES_3D="$2"; shift 2 ;;
        --prepare-max-3d) PREPARE_MAX_3D="$2"; shift 2 ;;
        --t-start-3d) T_START_3D="$2"; shift 2 ;;
        --no-3d) SIZES_3D=""; shift ;;
        --no-2d) SIZES=""; shift ;;
        -h|--help) sed -n 2,69p "$0"; exit 0 ;;
        *) echo "unknown option $1" >&2; exit 2 ;;
    esac
done

OUT="$ROOT/out/bench"
mkdir -p "$OUT"

# --- tools: LAMMPS (installed from Debian if missing), numpy, the engine
LMP="$(bash scripts/lammps/ensure_lammps.sh)"
python3 -c "import numpy" 2>/dev/null || python3 -m pip install -q numpy || apt-get install -y -qq python3-numpy
TARGET="${CARGO_TARGET_DIR:-$ROOT/target}"
DEM="${DEM:-$TARGET/release/dem}"
if [ -z "${DEM_NO_BUILD:-}" ]; then
    cargo build --release -q -p granular-dem --bin dem
fi
[ -x "$DEM" ] || { echo "no engine binary at $DEM" >&2; exit 1; }

# two copies at once need two cores and taskset
COPIES=0
if [ "$(nproc)" -ge 2 ] && command -v taskset >/dev/null; then COPIES=1; fi

MPI_OK=0
if command -v mpirun >/dev/null && ldd "$LMP" | grep -q libmpi; then MPI_OK=1; fi

RESULTS="$OUT/results.jsonl"
: > "$RESULTS"
echo "LAMMPS: $LMP ($("$LMP" -h | sed -n 's/^Large-scale.* - \(.*\)$/\1/p' | head -1)), MPI ranks: $([ $MPI_OK = 1 ] && echo '1 and 2' || echo '1 only')"
echo "engine: $DEM;  cores: $(nproc);  load average at start: $(cut -d' ' -f1-3 /proc/loadavg)"

# better A B: of two JSON lines, the one with the smaller "seconds" (A may be empty)
better() {
    python3 - "$1" "$2" <<'EOF'
import json, sys
a, b = sys.argv[1], sys.argv[2]
if not a: print(b)
else: print(a if json.loads(a)["seconds"] <= json.loads(b)["seconds"] else b)
EOF
}

# best_of R cmd...: run cmd R times, keep the JSON line with the smallest "seconds"
best_of() {
    local r="$1"; shift
    local best=""
    for _ in $(seq "$r"); do
        best="$(better "$best" "$("$@" | tail -1)")"
    done
    echo "$best"
}

# two_copies PACK K: two 1-thread engine runs at once, one pinned to each of
# the first two cores; one JSON line: "seconds" the slower copy's, the ns per
# particle-step their mean ("copies": each). What two threads could reach if
# they shared nothing: the host's own limit on running both cores at once
# (shared caches, memory, and on a VM the host's placement of the vCPUs).
two_copies() {
    local a b
    a="$(mktemp)"; b="$(mktemp)"
    taskset -c 0 "$DEM" bench --packing "$1" --steps "$2" --threads 1 | tail -1 > "$a" &
    taskset -c 1 "$DEM" bench --packing "$1" --steps "$2" --threads 1 | tail -1 > "$b"
    wait
    python3 - "$a" "$b" <<'EOF'
import json, sys
r = [json.load(open(f)) for f in sys.argv[1:]]
ns = [x["ns_per_particle_step"] for x in r]
out = dict(r[0], seconds=max(x["seconds"] for x in r), copies=ns,
           ns_per_particle_step=sum(ns) / len(ns))
print(json.dumps(out))
EOF
    rm -f "$a" "$b"
}

# record CODE DIM PAR LABEL LINE: append a run to $RESULTS and print it
record() {
    echo "{\"code\":\"$1\",\"dim\":$2,\"par\":$3,\"run\":$5}" >> "$RESULTS"
    echo "  $4 $5"
}

json_get() { python3 -c "import json,sys; print(json.loads(sys.argv[1])[sys.argv[2]])" "$1" "$2"; }

# ensure_packing DIM N: the cached packing of N grains in DIM dimensions
# (prepared, or tiled from a prepared smaller one); prints its path.
ensure_packing() {
    local dim="$1" n="$2" prefix pmax tstart
    if [ "$dim" = 3 ]; then
        prefix="$OUT/packing3d_n"; pmax="$PREPARE_MAX_3D"; tstart="$T_START_3D"
    else
        prefix="$OUT/packing_n"; pmax="$PREPARE_MAX"; tstart="$T_START"
    fi
    local pack="$prefix$n.json"
    # a tiled packing without its settle log is from before the seams were
    # mirrored and settled (plain copies, not at rest): make it again
    if [ -f "$pack" ] && { [ "$n" -le "$pmax" ] || [ -f "$pack.settle.log" ]; }; then
        echo "$pack"; return
    fi
    if [ "$n" -le "$pmax" ]; then
        echo "preparing ${dim}D N=$n (dem prepare --dim $dim --t-start $tstart, cached in $pack) ..." >&2
        "$DEM" prepare --dim "$dim" --n "$n" --seed 1 --t-start "$tstart" --out "$pack.tmp" > "$pack.prepare.log"
        mv "$pack.tmp" "$pack"
    else
        # tile the largest prepared size N0 <= pmax with N = N0 k^dim
        local src="" kt="" k n0
        for k in 2 3 4 8 16 32 64; do
            n0=$(( n / k ** dim ))
            if [ $(( n0 * k ** dim )) -eq "$n" ] && [ "$n0" -le "$pmax" ] && [ "$n0" -ge 64 ]; then
                src="$prefix$n0.json"; kt=$k; break
            fi
        done
        [ -n "$src" ] || { echo "cannot tile ${dim}D N=$n from a size <= $pmax" >&2; exit 1; }
        if [ ! -f "$src" ]; then
            echo "preparing ${dim}D N=$n0 (dem prepare --dim $dim --t-start $tstart) to tile ..." >&2
            "$DEM" prepare --dim "$dim" --n "$n0" --seed 1 --t-start "$tstart" --out "$src.tmp" > "$src.prepare.log"
            mv "$src.tmp" "$src"
        fi
        # mirrored tiles (tile_packing.py's default), then let the seams
        # relax elastically (their contacts carry twice the wall force they
        # replace): plain copies rearrange and drain the packing
        local settle="$SETTLE_2D"; [ "$dim" = 3 ] && settle="$SETTLE_3D"
        python3 scripts/lammps/tile_packing.py "$src" "$kt" "$pack.tiled" >&2
        "$DEM" settle --packing "$pack.tiled" --time "$settle" --out "$pack.tmp" > "$pack.settle.log"
        rm "$pack.tiled"
        mv "$pack.tmp" "$pack"
    fi
    echo "$pack"
}

# bench_size DIM N: calibrate, then time both codes on the packing of N
# grains in DIM dimensions; appends the runs to $RESULTS.
bench_size() {
    local dim="$1" N="$2"
    local PACK
    PACK="$(ensure_packing "$dim" "$N")"
    local RUN_LAMMPS=1
    if [ "$N" -ge 65536 ] && [ "$LAMMPS_65536" = 0 ]; then RUN_LAMMPS=0; fi

    # --- calibration: ~2e6 particle-steps (a fraction of a second) per code
    local K0=$(( 2000000 / N )); [ "$K0" -lt 20 ] && K0=20
    local E1 E2 L1 T K
    E1=$(json_get "$("$DEM" bench --packing "$PACK" --steps "$K0" --threads 1 | tail -1)" seconds)
    E2=$(json_get "$("$DEM" bench --packing "$PACK" --steps "$K0" --threads 2 | tail -1)" seconds)
    T="$E1 $E2"
    if [ "$RUN_LAMMPS" = 1 ]; then
        L1=$(json_get "$(python3 scripts/lammps/bench_lammps.py --packing "$PACK" --steps "$K0" --procs 1)" seconds)
        T="$T $L1"
    fi
    K=$(python3 - "$K0" "$SECONDS_TARGET" $T <<'EOF'
import sys
k0, target = int(sys.argv[1]), float(sys.argv[2])
t = [max(float(x), 1e-6) for x in sys.argv[3:]]
k = k0 * target / min(t)              # fastest configuration ~ target seconds
k = min(k, k0 * 12.0 / max(t))        # no run longer than ~12 s
print(max(k0, int(k)))
EOF
)
    echo "${dim}D N=$N: $K steps"
    local P line PROCS r b1="" b2="" bc=""
    # 1 thread, 2 threads and two 1-thread copies at once, interleaved in
    # each round (the host's speed drifts from minute to minute), best of
    # each kept
    for r in $(seq "$REPEAT"); do
        b1="$(better "$b1" "$("$DEM" bench --packing "$PACK" --steps "$K" --threads 1 | tail -1)")"
        b2="$(better "$b2" "$("$DEM" bench --packing "$PACK" --steps "$K" --threads 2 | tail -1)")"
        [ "$COPIES" = 1 ] && bc="$(better "$bc" "$(two_copies "$PACK" "$K")")"
    done
    record engine "$dim" 1 "engine 1 thread: " "$b1"
    record engine "$dim" 2 "engine 2 threads:" "$b2"
    [ "$COPIES" = 1 ] && record engine "$dim" '"copies"' "engine, two 1-thread copies at once:" "$bc"
    if [ "$RUN_LAMMPS" = 1 ]; then
        PROCS="1"; [ "$MPI_OK" = 1 ] && PROCS="1 2"
        for P in $PROCS; do
            line="$(best_of "$REPEAT" python3 scripts/lammps/bench_lammps.py --packing "$PACK" --steps "$K" --procs "$P")"
            record lammps "$dim" "$P" "LAMMPS $P rank(s):  " "$line"
        done
    fi
}

for N in $SIZES; do bench_size 2 "$N"; done
for N in $SIZES_3D; do bench_size 3 "$N"; done

echo "load average at end: $(cut -d' ' -f1-3 /proc/loadavg)"
if python3 -c "import os,sys; sys.exit(0 if os.getloadavg()[0] > 0.5 * os.cpu_count() else 1)"; then
    echo "WARNING: the machine was busy with other jobs: the 2-thread / 2-rank figures" \
         "(and, less so, the serial ones) are not representative"
fi
python3 - "$RESULTS" <<'EOF'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
by = {}
for r in rows:
    by.setdefault((r.get("dim", 2), r["run"]["n"]), {})[(r["code"], r["par"])] = r["run"]
def f(x, fmt="{:.1f}"):
    return fmt.format(x) if x is not None else "-"
print()
print("ns per particle-step (lower is better); engine = granular-dem `dem bench`, "
      "LAMMPS = gran/hooke/history, serial / 2 MPI ranks")
hdr = (f"{'dim':>3} {'N':>7} {'steps':>7} {'eng 1T':>8} {'eng 2T':>8} {'speedup':>8} {'2 copies':>9} "
       f"{'ceiling':>8} {'eff':>5} {'LMP 1P':>8} {'LMP 2P':>8} {'eng1/LMP1':>10} {'eng2/LMP2':>10}")
print(hdr); print("-" * len(hdr))
for dim, n in sorted(by):
    d = by[(dim, n)]
    g = lambda k: d[k]["ns_per_particle_step"] if k in d else None
    e1, e2, l1, l2 = g(("engine", 1)), g(("engine", 2)), g(("lammps", 1)), g(("lammps", 2))
    c = g(("engine", "copies"))
    steps = d.get(("engine", 1), d.get(("lammps", 1), {})).get("steps", "-")
    sp = e1 / e2 if e1 and e2 else None
    ceil = 2 * e1 / c if e1 and c else None
    eff = sp / ceil if sp and ceil else None
    r1 = e1 / l1 if e1 and l1 else None
    r2 = e2 / l2 if e2 and l2 else None
    print(f"{dim:>3} {n:>7} {steps:>7} {f(e1):>8} {f(e2):>8} {f(sp, '{:.2f}'):>8} {f(c):>9} "
          f"{f(ceil, '{:.2f}'):>8} {f(eff, '{:.2f}'):>5} {f(l1):>8} {f(l2):>8} "
          f"{f(r1, '{:.2f}'):>10} {f(r2, '{:.2f}'):>10}")
print("(speedup = engine 1 thread / 2 threads; 2 copies = ns per particle-step of each of two\n"
      " 1-thread runs at once, one per core; ceiling = 2 x eng 1T / 2 copies, the speedup two\n"
      " threads sharing nothing would get on this host now; eff = speedup / ceiling;\n"
      " ratio < 1: the engine is faster than LAMMPS)")
print()
print("same packing, same dynamics? touching grain pairs at the first / last timed step, "
      "grains' kinetic energy at the end (serial runs)")
hdr = f"{'dim':>3} {'N':>7} {'eng M0':>8} {'LMP M0':>8} {'eng M1':>8} {'LMP M1':>8} {'eng Ekin1':>10} {'LMP Ekin1':>10}"
print(hdr); print("-" * len(hdr))
mismatch = []
for dim, n in sorted(by):
    e, l = by[(dim, n)].get(("engine", 1), {}), by[(dim, n)].get(("lammps", 1), {})
    g = lambda r, k: r.get(k)
    print(f"{dim:>3} {n:>7} {f(g(e, 'contacts_start'), '{}'):>8} {f(g(l, 'contacts_start'), '{}'):>8} "
          f"{f(g(e, 'contacts_end'), '{}'):>8} {f(g(l, 'contacts_end'), '{}'):>8} "
          f"{f(g(e, 'kinetic_energy_end'), '{:.2e}'):>10} {f(g(l, 'kinetic_energy_end'), '{:.2e}'):>10}")
    if e and l and e.get("contacts_start") != l.get("contacts_start"):
        mismatch.append(f"{dim}D N={n}")
if mismatch:
    print("WARNING: the codes count different contacts at the start (" + ", ".join(mismatch) +
          "): they did not read the same packing")
EOF
