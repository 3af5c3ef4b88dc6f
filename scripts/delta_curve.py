#!/usr/bin/env python3
"""The error Delta = |df_ext/dt - k v| / |df_ext/dt| [3.13] during quasi-static
loading, for runs of different stiffness (model.md 7; issue 4: at kn = 1600
Delta stays small until just before failure, at kn = 160 it is clearly larger).

Reads each RUN_DIR's stiffness.csv, timeseries.csv and summary.json (written
by the analyzer, e.g. `scripts/run.sh config/biaxial_16.yaml -p simulator.kn:=160
-p simulator.kt:=160 --out out/kn160`), and writes

  OUT.png   mean Delta in bins of f/f_fail (0.05 wide) for each run, log axis
  OUT.md    the same figures as a table: mean and median Delta per stage of
            the loading (f/f_fail in (0, 0.5], (0.5, 0.9], (0.9, 0.99],
            (0.99, 1] up to t_fail, and after t_fail)

The first report (the prepared state) is left out.

Usage: scripts/delta_curve.py OUT RUN_DIR [RUN_DIR ...]
"""
import csv
import json
import math
import statistics
import sys
from pathlib import Path

STAGES = [(0.0, 0.5), (0.5, 0.9), (0.9, 0.99), (0.99, 1.0)]


def load(run):
    run = Path(run)
    summary = json.loads((run / "summary.json").read_text())
    with open(run / "timeseries.csv") as f:
        ts = [(float(r["time"]), float(r["f_over_f0"])) for r in csv.DictReader(f)]
    with open(run / "stiffness.csv") as f:
        st = [(float(r["time"]), float(r["response_error"])) for r in csv.DictReader(f)]
    times = [t for t, _ in ts]

    def load_at(t):  # f/f0 of the nearest Observables
        import bisect
        k = min(max(bisect.bisect_left(times, t), 0), len(times) - 1)
        return ts[k][1]

    f_fail = summary["f_fail_over_f0"]
    t_fail = summary["t_fail"]
    # The first report is the prepared state (mu = 0 during preparation).
    rows = [(t, load_at(t) / f_fail, d) for t, d in st[1:] if math.isfinite(d)]
    return summary, t_fail, rows


def describe(values):
    return (statistics.fmean(values), statistics.median(values), len(values)) if values else (None, None, 0)


def main(out, runs):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4.5))
    lines = ["| run | kn | f_fail/f0 | stage (f/f_fail) | mean Delta | median Delta | reports |",
             "|---|---|---|---|---|---|---|"]
    for run in runs:
        summary, t_fail, rows = load(run)
        label = f"{Path(run).name} (kn = {summary.get('kn')})"
        bins = {}
        for t, x, d in rows:
            if t <= t_fail:
                bins.setdefault(min(int(x / 0.05), 19), []).append(d)
        xs = sorted(bins)
        ax.semilogy([0.05 * (b + 0.5) for b in xs], [statistics.fmean(bins[b]) for b in xs],
                    "o-", ms=3, label=label)
        for lo, hi in STAGES:
            m, med, n = describe([d for t, x, d in rows if t <= t_fail and lo < x <= hi])
            lines.append(f"| {Path(run).name} | {summary.get('kn')} | {summary['f_fail_over_f0']:.4f} | "
                         f"({lo}, {hi}] | {m if m is None else f'{m:.3g}'} | "
                         f"{med if med is None else f'{med:.3g}'} | {n} |")
        m, med, n = describe([d for t, x, d in rows if t > t_fail])
        lines.append(f"| {Path(run).name} | {summary.get('kn')} | | after t_fail | "
                     f"{m if m is None else f'{m:.3g}'} | {med if med is None else f'{med:.3g}'} | {n} |")
    ax.set_xlabel(r"$f / f_{fail}$")
    ax.set_ylabel(r"mean $\Delta = |\dot f_{ext} - k v| / |\dot f_{ext}|$ (bins of 0.05)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(f"{out}.png", dpi=120)
    Path(f"{out}.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2:])
