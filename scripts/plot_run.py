#!/usr/bin/env python3
"""Plots of one biaxial (2D) or triaxial (3D) run from the files in its output folder.

Reads DIR/timeseries.csv, DIR/summary.json, and if present DIR/alerts.jsonl
(one JSON alert per line, with at least "kind" and "time") and
DIR/final_packing.json (positions, radii, contacts with status). Writes:

  stress_strain.png    deviatoric stress against deviatoric strain
  ekin.png             grain kinetic energy against f/f0, log axis, precursors marked
  sliding.png          M_s / M against f/f0, precursor alerts marked
  final_packing.png    the last packing, sliding contacts in red (3D: its
                       projection on the x-z plane, z the loaded axis)

and, if DIR/stiffness.csv (the analyzer's StiffnessReports) has rows:

  stiffness.png        v.k.v/v.v and v_th.k.v_th/v_th.v_th (symlog) against
                       t - t_fail from 10 T before failure on, log E_kin on a
                       second axis, the classified trigger marked
  delta.png            the mean error Delta = |df_ext/dt - k v|/|df_ext/dt|
                       [3.13] against f/f0 (running median over 11 reports)

and, if DIR/structure.csv (the analyzer's StructureReports, model.md 8, 2D
only: the analyzer skips them in 3D) has rows:

  structure_sliding.png  the final packing's sliding contacts with the
                       Mohr-Coulomb directions (at alpha_MC to the larger
                       principal stress) and the found band direction drawn
  clustering.png       the clustering t (thesis form and index of dispersion)
                       against f/f0
  sigma_r.png          sigma_r(Theta), each over its mean, at a few loads up
                       to failure
  rolling_profile.png  the binned mean rolling velocity across the band (line
                       at 45 or 135 deg, whichever is nearer the peak at
                       failure), each report over its mean, as an image:
                       f/f0 upward, position across

Usage: scripts/plot_run.py DIR
"""
import csv
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import LineCollection, PatchCollection  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402


def read_columns(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    cols = {}
    for key in rows[0]:
        vals = []
        for r in rows:
            try:
                vals.append(float(r[key]))
            except (TypeError, ValueError):
                vals.append(float("nan"))
        cols[key] = vals
    return cols


def main(out):
    out = Path(out)
    ts = read_columns(out / "timeseries.csv")
    summary = json.loads((out / "summary.json").read_text())
    alerts = []
    if (out / "alerts.jsonl").exists():
        alerts = [json.loads(line) for line in (out / "alerts.jsonl").read_text().splitlines() if line.strip()]
    dim = summary.get("dim") or 2
    title = f"N = {summary.get('n')}{' (3D)' if dim == 3 else ''}, seed {summary.get('seed')}, mu = {summary.get('mu')}"
    f = ts["f_over_f0"]
    t = ts["time"]
    t_fail = summary.get("t_fail")
    pre = [a for a in alerts if a.get("kind") == "precursor"]

    def nearest(time):
        """Row index of the sample nearest to `time` (the series is in time order)."""
        lo, hi = 0, len(t) - 1
        while lo < hi:
            mid = (lo + hi) // 2
            if t[mid] < time:
                lo = mid + 1
            else:
                hi = mid
        return min((k for k in (lo - 1, lo) if 0 <= k < len(t)), key=lambda k: abs(t[k] - time))

    pre_rows = [nearest(a["time"]) for a in pre]
    f_fail = summary.get("f_fail_over_f0")

    def mark_load_axis(ax, precursor_values):
        """Precursors (at the given values) and f_fail on an f/f0 axis."""
        if pre_rows:
            ax.plot([f[k] for k in pre_rows], precursor_values, "rv", ms=5, label=f"precursors ({len(pre)})")
        if f_fail:
            ax.axvline(f_fail, color="k", ls="--", lw=0.8, label=r"$f_{fail}$")
        if pre_rows or f_fail:
            ax.legend()

    def save(fig, ax, xlabel, ylabel, path):
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(ts["deviatoric_strain"], ts["deviatoric_stress"], lw=1)
    save(fig, ax, r"deviatoric strain $\varepsilon$", r"deviatoric stress $\sigma_d$", out / "stress_strain.png")

    ekin = [a + b for a, b in zip(ts["kinetic_translational"], ts["kinetic_rotational"])]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.semilogy(f, [max(e, 1e-300) for e in ekin], lw=0.8)
    mark_load_axis(ax, [max(ekin[k], 1e-300) for k in pre_rows])
    save(fig, ax, r"$f / f_0$", r"$E_{kin}$ of the grains", out / "ekin.png")

    # From the first loading step on: at t = 0 every contact still counts as
    # sliding (mu = 0 during preparation, model.md 4).
    ratio = [ms / m if m > 0 and tk > 0 else float("nan")
             for ms, m, tk in zip(ts["sliding_contacts"], ts["contacts"], t)]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(f, ratio, lw=0.8)
    # Precursors at the M_s minimum of each (the alert's time).
    mark_load_axis(ax, [ratio[k] for k in pre_rows])
    save(fig, ax, r"$f / f_0$", r"$M_s / M$", out / "sliding.png")

    if (out / "stiffness.csv").exists() and sum(1 for _ in open(out / "stiffness.csv")) > 1:
        plot_stiffness(out, read_columns(out / "stiffness.csv"), ts, summary, title, nearest, f)

    if (out / "structure.csv").exists() and sum(1 for _ in open(out / "structure.csv")) > 2:
        plot_structure(out, read_columns(out / "structure.csv"), summary, title)

    packing = out / "final_packing.json"
    if packing.exists():
        p = json.loads(packing.read_text())
        d = p.get("dim") or 2
        # 3D: the x-z projection (spheres as their circles), walls x and z.
        up = 1 if d == 2 else 2
        x, y = p["position"][0::d], p["position"][up::d]
        fig, ax = plt.subplots(figsize=(6, 6))
        ax.add_collection(
            PatchCollection([Circle((a, b), r) for a, b, r in zip(x, y, p["radius"])], facecolor="0.85", edgecolor="0.4", lw=0.3)
        )
        c = p["contacts"]
        segs = {1: [], 2: []}
        for i, j, s in zip(c["i"], c["j"], p["status"]):
            segs[s].append([(x[i], y[i]), (x[j], y[j])])
        ax.add_collection(LineCollection(segs[1], colors="0.3", lw=0.5, label="non-sliding"))
        ax.add_collection(LineCollection(segs[2], colors="red", lw=1.2, label="sliding"))
        w = p.get("walls")
        if w and len(w) == 2 * d:
            w = w[:2] + w[2 * up:2 * up + 2]
            ax.plot([w[0], w[1], w[1], w[0], w[0]], [w[2], w[2], w[3], w[3], w[2]], "k-", lw=1)
        else:  # no wall positions (e.g. no Walls message matched the snapshot)
            r = max(p["radius"])
            w = [min(x) - r, max(x) + r, min(y) - r, max(y) + r]
        ax.set_aspect("equal")
        ax.set_xlim(w[0] - 0.02, w[1] + 0.02)
        ax.set_ylim(w[2] - 0.02, w[3] + 0.02)
        if d == 3:
            ax.set_xlabel("x")
            ax.set_ylabel("z (loaded)")
        ax.legend(loc="upper right", fontsize=8)
        ax.set_title(f"{title}, t = {p['time']:.1f}" + (f" (t_fail = {t_fail:.1f})" if t_fail else "")
                     + ("\nprojection on the x-z plane" if d == 3 else ""), fontsize=10)
        fig.tight_layout()
        fig.savefig(out / "final_packing.png", dpi=120)
        plt.close(fig)


def plot_stiffness(out, st, ts, summary, title, nearest, f):
    t_fail = summary.get("t_fail")
    ts_t = ts["time"]
    ekin = [a + b for a, b in zip(ts["kinetic_translational"], ts["kinetic_rotational"])]
    # The first report is the prepared state (mu = 0 during preparation), not loading.
    keep = list(range(1, len(st["time"])))
    if not keep:
        return
    ref = t_fail if t_fail is not None else st["time"][keep[-1]]
    lo = ref - 10.0
    win = [k for k in keep if st["time"][k] >= lo]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    x = [st["time"][k] - ref for k in win]
    ax.plot(x, [st["scalar_stiffness"][k] for k in win], "b.-", lw=0.8, ms=3,
            label=r"$v\cdot k\cdot v / v\cdot v$")
    ax.plot(x, [st["threshold_stiffness"][k] for k in win], "g.-", lw=0.8, ms=3,
            label=r"$v_{th}\cdot k\cdot v_{th} / v_{th}\cdot v_{th}$")
    ax.axhline(0, color="0.5", lw=0.5)
    ax.set_yscale("symlog", linthresh=1.0)
    ax.set_xlabel(r"$t - t_{fail}$" if t_fail is not None else r"$t - t_{last}$")
    ax.set_ylabel("stiffness [p]")
    trig = summary.get("stiffness", {}) or {}
    detail = trig.get("trigger_detail") or {}
    if detail.get("trigger_time") is not None:
        ax.axvline(detail["trigger_time"] - ref, color="r", ls=":", lw=1,
                   label=f"trigger: {summary.get('trigger')}")
    ax2 = ax.twinx()
    rows = [k for k, tk in enumerate(ts_t) if tk >= lo]
    ax2.semilogy([ts_t[k] - ref for k in rows], [max(ekin[k], 1e-300) for k in rows], "k-",
                 lw=0.6, alpha=0.6, label=r"$E_{kin}$")
    ax2.set_ylabel(r"$E_{kin}$ of the grains (log)")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=8, loc="lower left")
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(out / "stiffness.png", dpi=120)
    plt.close(fig)

    delta = [st["response_error"][k] for k in keep]
    load = [f[nearest(st["time"][k])] for k in keep]
    half = 5
    med = [sorted(delta[max(0, i - half):i + half + 1])[len(delta[max(0, i - half):i + half + 1]) // 2]
           for i in range(len(delta))]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.semilogy(load, delta, ".", ms=2, color="0.6", label=r"$\Delta$ per report")
    ax.semilogy(load, med, "b-", lw=1, label="running median (11)")
    if summary.get("f_fail_over_f0"):
        ax.axvline(summary["f_fail_over_f0"], color="k", ls="--", lw=0.8, label=r"$f_{fail}$")
    ax.legend(fontsize=8)
    ax.set_xlabel(r"$f / f_0$")
    ax.set_ylabel(r"$\Delta = |\dot f_{ext} - k v| / |\dot f_{ext}|$")
    ax.set_title(f"{title}, kn = {summary.get('kn')}")
    fig.tight_layout()
    fig.savefig(out / "delta.png", dpi=120)
    plt.close(fig)


def plot_structure(out, sr, summary, title):
    f_fail = summary.get("f_fail_over_f0")
    t_fail = summary.get("t_fail")
    # The first report is the prepared state (every contact sliding at mu = 0).
    keep = [k for k in range(1, len(sr["time"])) if sr["f_over_f0"][k] == sr["f_over_f0"][k]]
    load = [sr["f_over_f0"][k] for k in keep]

    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(load, [sr["t_thesis"][k] for k in keep], "b.-", lw=0.8, ms=3,
            label=r"$t = (\sigma^2 - \bar M_s)/\sqrt{2/(n-1)}$")
    ax.plot(load, [sr["t_dispersion"][k] for k in keep], "g.-", lw=0.8, ms=3,
            label=r"$t = (\sigma^2/\bar M_s - 1)/\sqrt{2/(n-1)}$")
    ax.axhline(0, color="0.5", lw=0.5)
    if f_fail:
        ax.axvline(f_fail, color="k", ls="--", lw=0.8, label=r"$f_{fail}$")
    ax.legend(fontsize=8)
    ax.set_xlabel(r"$f / f_0$")
    ax.set_ylabel("clustering t of sliding contacts over boxes")
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(out / "clustering.png", dpi=120)
    plt.close(fig)

    profiles_path = out / "structure_profiles.json"
    if not profiles_path.exists():
        return
    prof = [r for r in json.loads(profiles_path.read_text())["reports"][1:]
            if r["f_over_f0"] is not None]
    if not prof:
        return
    before = [r for r in prof if t_fail is None or r["time"] <= t_fail] or prof
    fig, ax = plt.subplots(figsize=(6, 4))
    picks = sorted({round(q * (len(before) - 1)) for q in (0.0, 0.5, 0.8, 0.95, 1.0)})
    for k in picks:
        r = before[k]
        # Over its mean over Theta: the level grows by orders of magnitude with the load.
        mean = sum(r["sigma_r"]) / 180 or 1.0
        ax.plot(range(180), [v / mean for v in r["sigma_r"]], lw=0.9,
                label=f"f/f0 = {r['f_over_f0']:.3f}")
    ax.set_xlabel(r"$\Theta$ [deg]")
    ax.set_ylabel(r"$\sigma_r(\Theta)$ / mean over $\Theta$")
    ax.legend(fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(out / "sigma_r.png", dpi=120)
    plt.close(fig)

    # Across the band at failure: the stored line (45 or 135 deg) nearer its peak.
    peak = before[-1]["theta_peak"]
    theta = 45 if abs(peak - 45) <= abs(peak - 135) else 135
    radius = sr["circle_radius"][-1]
    # Each row over its own mean: the rolling speeds grow by orders of
    # magnitude towards failure, the band is where a row stands out.
    image = []
    for r in prof:
        row = [float("nan") if v is None else v for v in r[f"profile_{theta}"]]
        filled = [v for v in row if v == v]
        mean = sum(filled) / len(filled) if filled else 0.0
        image.append([v / mean if mean > 0 else float("nan") for v in row])
    loads = [r["f_over_f0"] for r in prof]
    fig, ax = plt.subplots(figsize=(6, 5))
    bins = len(image[0])
    xs = [-radius + 2 * radius * b / bins for b in range(bins + 1)]
    ys = [loads[0]] + [0.5 * (a + b) for a, b in zip(loads, loads[1:])] + [loads[-1]]
    mesh = ax.pcolormesh(xs, ys, image, shading="flat", cmap="viridis", vmin=0.0, vmax=3.0)
    fig.colorbar(mesh, ax=ax, label=r"mean $v_r$ per bin / mean over the bins")
    if f_fail:
        ax.axhline(f_fail, color="w", ls="--", lw=0.8)
    ax.set_xlabel(f"position along the line at {theta} deg (across the band) [L]")
    ax.set_ylabel(r"$f / f_0$")
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(out / "rolling_profile.png", dpi=120)
    plt.close(fig)

    packing = out / "final_packing.json"
    if not packing.exists():
        return
    p = json.loads(packing.read_text())
    x, y = p["position"][0::2], p["position"][1::2]
    w = p.get("walls")
    if not w or len(w) < 4:
        return
    fig, ax = plt.subplots(figsize=(6, 6))
    ax.add_collection(PatchCollection([Circle((a, b), r) for a, b, r in zip(x, y, p["radius"])],
                                      facecolor="0.92", edgecolor="0.7", lw=0.2))
    c = p["contacts"]
    segs = [[(x[i], y[i]), (x[j], y[j])] for i, j, s in zip(c["i"], c["j"], p["status"]) if s == 2]
    ax.add_collection(LineCollection(segs, colors="red", lw=1.2, label=f"sliding ({len(segs)})"))
    ax.plot([w[0], w[1], w[1], w[0], w[0]], [w[2], w[2], w[3], w[3], w[2]], "k-", lw=1)
    cx, cy = 0.5 * (w[0] + w[1]), 0.5 * (w[2] + w[3])
    half = 0.5 * max(w[1] - w[0], w[3] - w[2])
    import math
    alpha = sr["mohr_coulomb_angle"][-1]
    # The larger principal stress is along y (the loaded axis) when sigma_d > 0.
    major = 90.0 if summary.get("f_fail_over_f0") is None or sr["f_over_f0"][-1] >= 1.0 else 0.0
    if alpha == alpha:
        for k, a in enumerate((major - alpha, major + alpha)):
            e = (math.cos(math.radians(a)), math.sin(math.radians(a)))
            ax.plot([cx - half * e[0], cx + half * e[0]], [cy - half * e[1], cy + half * e[1]], "b-",
                    lw=1, label=rf"Mohr-Coulomb, $\alpha_{{MC}}$ = {alpha:.1f} deg" if k == 0 else None)
    band = sr["band_direction"][-1]
    e = (math.cos(math.radians(band)), math.sin(math.radians(band)))
    ax.plot([cx - half * e[0], cx + half * e[0]], [cy - half * e[1], cy + half * e[1]], "g--", lw=1,
            label=f"band direction {band:.0f} deg")
    ax.set_aspect("equal")
    ax.set_xlim(w[0] - 0.02, w[1] + 0.02)
    ax.set_ylim(w[2] - 0.02, w[3] + 0.02)
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(f"{title}, t = {p['time']:.1f}: sliding contacts")
    fig.tight_layout()
    fig.savefig(out / "structure_sliding.png", dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])
