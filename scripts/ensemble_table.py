#!/usr/bin/env python3
"""Aggregate table and plots of an ensemble of runs (scripts/ensemble.sh).

Reads DIR/s<seed>/summary.json for every seed and writes into DIR:

  runs.csv        one row per seed: status, f_fail/f0, t_fail, trigger,
                  beta_ekin, packing fraction, H at t = 0 and minimum, null
                  modes at the trigger, precursors, wall time
  ensemble.csv    the aggregate: for each quantity count, mean, sd (sample
                  standard deviation, n - 1), min, max; trigger counts
  ensemble.md     the same as a markdown table
  ensemble_ffail.png    f_fail/f0 per seed, coloured by trigger
  ensemble_beta.png     beta_ekin against f_fail/f0

Means are over the runs where the value is known (null values are left
out, never filled in); `count` says how many.

Usage: scripts/ensemble_table.py DIR --seeds A..B [--wall-time SECONDS]
"""
import argparse
import csv
import json
import math
import statistics
from pathlib import Path

QUANTITIES = [
    ("f_fail_over_f0", "f_fail/f0"),
    ("beta_ekin", "beta (E_kin ~ exp(beta t)) [1/T]"),
    ("packing_fraction", "packing fraction"),
    ("hyperstatic_t0", "H at t = 0"),
    ("hyperstatic_min", "H minimum before failure"),
    ("t_fail", "t_fail [T]"),
    ("precursors", "precursors"),
]
TRIGGERS = ["instability", "null_mode", "ambushed", None]
RUN_COLUMNS = ["seed", "status", "f_fail_over_f0", "t_fail", "trigger", "beta_ekin",
               "packing_fraction", "hyperstatic_t0", "hyperstatic_min",
               "null_modes_at_trigger", "precursors", "wall_time_s"]


def load(dir_, seeds):
    runs = []
    for s in seeds:
        d = dir_ / f"s{s}"
        status = (d / "exit_status").read_text().strip() if (d / "exit_status").exists() else "0"
        try:
            summary = json.loads((d / "summary.json").read_text())
        except (OSError, ValueError):
            summary = {}
            status = status if status != "0" else "no summary"
        row = {"seed": s, "status": status}
        row.update({k: summary.get(k) for k in RUN_COLUMNS if k not in ("seed", "status")})
        runs.append(row)
    return runs


def stats(values):
    v = [x for x in values if isinstance(x, (int, float)) and math.isfinite(x)]
    if not v:
        return {"count": 0, "mean": None, "sd": None, "min": None, "max": None}
    return {"count": len(v), "mean": statistics.fmean(v),
            "sd": statistics.stdev(v) if len(v) > 1 else None, "min": min(v), "max": max(v)}


def fmt(x):
    if x is None:
        return ""
    if isinstance(x, float):
        return f"{x:.4g}"
    return str(x)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir", type=Path)
    ap.add_argument("--seeds", required=True, help="A..B")
    ap.add_argument("--wall-time", type=float, default=None)
    args = ap.parse_args()
    a, b = (int(x) for x in args.seeds.split(".."))
    runs = load(args.dir, range(a, b + 1))
    ok = [r for r in runs if r["status"] == "0"]

    with open(args.dir / "runs.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=RUN_COLUMNS)
        w.writeheader()
        for r in runs:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in RUN_COLUMNS})

    agg = [(key, label, stats([r[key] for r in ok])) for key, label in QUANTITIES]
    counts = {t: sum(1 for r in ok if r["trigger"] == t) for t in TRIGGERS}
    with open(args.dir / "ensemble.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["quantity", "count", "mean", "sd", "min", "max"])
        for key, _, s in agg:
            w.writerow([key] + [fmt(s[c]) for c in ("count", "mean", "sd", "min", "max")])
        for t, c in counts.items():
            w.writerow([f"trigger_{t or 'null'}", c, "", "", "", ""])
        w.writerow(["runs", len(runs), "", "", "", ""])
        w.writerow(["runs_ok", len(ok), "", "", "", ""])
        if args.wall_time is not None:
            w.writerow(["wall_time_s", "", fmt(args.wall_time), "", "", ""])

    lines = [f"Ensemble of {len(runs)} runs (seeds {a}..{b}), {len(ok)} completed"
             + (f", wall time {args.wall_time:.0f} s" if args.wall_time is not None else ""),
             "", "| quantity | n | mean | sd | min | max |", "|---|---|---|---|---|---|"]
    for _, label, s in agg:
        lines.append(f"| {label} | {s['count']} | " + " | ".join(
            fmt(s[c]) for c in ("mean", "sd", "min", "max")) + " |")
    lines += ["", "| trigger | runs |", "|---|---|"]
    lines += [f"| {t or 'null (not classified)'} | {c} |" for t, c in counts.items()]
    failed = [r for r in runs if r["status"] != "0"]
    if failed:
        lines += ["", "Failed runs: " + ", ".join(f"seed {r['seed']} ({r['status']})" for r in failed)]
    (args.dir / "ensemble.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    colours = {"instability": "tab:red", "null_mode": "tab:blue", "ambushed": "tab:orange",
               None: "tab:gray"}
    fig, ax = plt.subplots(figsize=(7, 4))
    for t in TRIGGERS:
        pts = [(r["seed"], r["f_fail_over_f0"]) for r in ok
               if r["trigger"] == t and r["f_fail_over_f0"] is not None]
        if pts:
            ax.scatter(*zip(*pts), color=colours[t], label=t or "not classified")
    ax.set_xlabel("seed")
    ax.set_ylabel("f_fail / f0")
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.dir / "ensemble_ffail.png", dpi=120)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 4))
    for t in TRIGGERS:
        pts = [(r["f_fail_over_f0"], r["beta_ekin"]) for r in ok if r["trigger"] == t
               and r["f_fail_over_f0"] is not None and r["beta_ekin"] is not None]
        if pts:
            ax.scatter(*zip(*pts), color=colours[t], label=t or "not classified")
    ax.set_xlabel("f_fail / f0")
    ax.set_ylabel("beta_ekin [1/T]")
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.dir / "ensemble_beta.png", dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
