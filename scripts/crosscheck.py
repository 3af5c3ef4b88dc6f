#!/usr/bin/env python3
"""Cross-check the engine (granular-dem, `dem trajectory`) against LAMMPS.

Same packing, same velocities, mu = 0.25, fixed frictionless walls in both
codes, 2D disks or 3D spheres; LAMMPS runs pair_style granular with absolute
(velocity) damping, the law of model.md section 2
(scripts/lammps/in.crosscheck.lmp, `-var dim 2|3`). Compared at every dumped
step: positions, velocities, kinetic energy, the set of touching pairs, their
normal and tangential forces (3D: the tangential force vector) and their
status (closed / sliding / open).
Exit status: 0 agreement, 1 disagreement, 2 the LAMMPS set-up itself failed its
checks (wall law or pair law against the numpy reference).

Usage (from the repository root):
  scripts/crosscheck.py                       # 2D, N=256, dem prepare, 4000 steps
  scripts/crosscheck.py --n 256 --seed 1 --steps 4000 --every 100 --perturb 0.02
  scripts/crosscheck.py --dim 3               # 3D, N=200: dem prepare --dim 3 --t-start -5
                                              # (~40 s), then ~30 s for the check
  scripts/crosscheck.py --packing P.json      # an existing packing (2D or 3D, its `dim`)
  scripts/crosscheck.py --self-test [--dim 3] # no engine: a synthetic packing and
                                              # the numpy reference in its place
  scripts/crosscheck.py --engine-scale kt=1.05  # a deliberate 5 % error in the
                                              # engine's kt: must exit 1

Three codes take part:
  engine    target/release/dem (built here with cargo if missing);
  LAMMPS    Debian's lmp (installed if missing), in.crosscheck.lmp;
  reference scripts/lammps/refdem.py, numpy, used twice:
            - with LAMMPS's kinematics (no (1 + D_n/(r_i+r_j)) factor, torque
              lever r - delta/2 as LAMMPS's pair granular, LAMMPS's set-up and,
              in 3D, its tangent-plane rule): must reproduce LAMMPS to
              rounding; this proves the LAMMPS input implements the law we
              think (pair law, wall law, masses, inertia, integrator);
            - with model.md's kinematics (the factor on, lever r) and the
              engine's set-up and tangent-plane rule: must reproduce the engine
              to rounding (information: it says which law the engine runs).

Tolerances (why): the engine and LAMMPS do not compute the same law exactly.
  (a) model.md [2.4] multiplies the translational part of the tangential rate
      by (1 + D_n/(r_i+r_j)), LAMMPS does not: a relative difference of
      eps = max delta/(r_i+r_j) (delta = -D_n, the overlap), ~1e-3 in a dense
      packing at these stiffnesses;
  (b) the torque lever arm: the engine uses r, LAMMPS's pair granular r - delta/2
      (we measured it: the reference only reproduces LAMMPS with r - delta/2),
      a relative difference delta/(2r), the same order as eps;
  (c) LAMMPS's compute pair/local re-evaluates the contact forces with the
      full-step velocities; we convert them back to the half-step velocities
      of the force evaluation (what the engine reports), see
      lammps_forces_at_half_step; the conversion is exact except for contacts
      that slide at the dump, where it is exact when they also slid during
      the step.
  (e) 3D only, the tangent plane: both codes turn the spring into the
      current tangent plane before xi += v_t dt by projecting it (xi -= (xi.n) n)
      and rescaling it to its old length; LAMMPS (pair granular,
      linear_history) skips this when |xi.n| kt <= 1e-10 mu F_n, the engine
      (math.rs tangent_rotate) never does. Neither turns the spring with the
      pair's spin about n. Measured with the reference (LAMMPS's law, one rule
      or the other, N=200 and N=400 3D packings): differences of 5e-13 in v,
      at most 2e-7 eps in any quantity -- rounding. LAMMPS itself (N=200,
      max|dv| of the reference against it): LAMMPS's rule 1.6e-13, the
      engine's 3.9e-13, projection without the rescaling 1.4e-12, no turning
      4.6e-5 -- so the rule read from LAMMPS's source is the one it runs, to
      its threshold, although check [1]'s 1e-9 tolerance only excludes "no
      turning". For scale: projecting without the rescaling changes ~1e-7 eps
      (the spring turns by ~1e-6 rad a step); not turning the spring at all
      1.0-2.4 eps in v and 0.6-3.3 eps in F_n, as much as (a): check [3]
      cannot tell a missing rotation from (a) and (b); check [2] (engine =
      reference to 1e-6) can.
  Both (a) and (b) perturb the dynamics by a relative amount ~eps. The run is
  damped (gamma = 0.9 sqrt(kn m), ~0.6 of critical) and short (a few contact
  periods), so differences do not grow exponentially the way they would in a
  long chaotic run; they do jump where a contact changes status (opens, starts
  or stops sliding) a step earlier in one code than in the other. Hence every
  difference is measured against eps times its natural scale, with a
  safety factor K (default 10, --k-tol):
    positions    max|dx|   <= K eps max|x(t) - x(0)|  (+ 1e-9 r_min rounding)
    velocities   max|dv|   <= K eps max|v|          (dv, v: v and r w)
    KE           |dKE|     <= K eps max KE
    forces       |dF_n|    <= K eps <F_n> + 2 kn max|dx| + gamma_n |dv_n|
                 |dF_t|    <= K eps <F_n> + 2 kn max|dx| + gamma_t |dv_t|
                 at each record and contact (the law difference ~eps F, plus
                 the stiffness times the trajectory difference actually
                 found -- itself bounded above; the tangential spring
                 integrates the relative displacement, so kt ~ kn times the
                 same bound covers it -- plus the damping times the
                 difference of the contact's own rates v_n, v_t between the
                 two records, LAMMPS's kinematics, full-step velocities).
                 The damping term was missing until the 3D check: a contact
                 that had just formed at N=400 (overlap 2e-6 of r_i + r_j)
                 carried dF_n = gamma_n dv_n = 1.2e-4 against kn dx = 3e-5,
                 at 0.995 of the old tolerance. It is per contact: a global
                 gamma max|dv| grows with the trajectory difference that an
                 error in gamma_n itself causes and let a 5 % error in
                 gamma_n pass in 2D)
    contacts     a pair present in one code only, or with another status,
                 must be borderline: overlap or |F_t|/(mu F_n) - 1 within the
                 same tolerances; any other mismatch is a failure.
  (d) t = 0: the initial force evaluation is a convention of each code.
      LAMMPS's set-up does not advance the springs and gives F_t = 0 where
      -gamma_t v_t exceeds mu F_n with a zero spring; the engine's
      (Simulation::evaluate_forces) does not advance them either but caps
      F_t at mu F_n there; both leave the springs at zero. The difference
      enters only the first half kick. It matters only with non-zero initial
      velocities (--perturb); the forces at step 0 are never compared.
      --match-start 1 (the default in 3D) removes it exactly: the engine
      starts from v'(0) whose half-step velocities are those of its own law
      with LAMMPS's convention (engine_start_matching_lammps; residual 0 to
      4e-18); step-0 velocities are then not compared either. Why in 3D:
      without it the first-kick offset (~5e-5, 2-9 eps) of a free rattler
      became a collision a few steps early, 72 eps in v at N=200 (exit 1);
      in 2D it stays within the tolerance (5 eps) and the default is the old
      behaviour. --squeeze starts from rest instead (walls moved inward),
      without this effect.

Measured (this machine, 2026-12-21; differences in eps, i.e. the worst
difference / tolerance times K = 10; force figures with the per-contact
damping term):
  2D N=256 seed 1 (eps 2.4e-3): v 5.2, F_n 1.3 (1.65 with the old force
      tolerance), F_t 1.1 (1.3), x 0.4, KE 0.3; with --match-start 1: v 1.1.
  3D (dem prepare --dim 3 --t-start -5, --perturb 0.02, 4000 steps):
      N=200 seed 1 (eps 7.0e-4): v 1.6, F_n 3.5, F_t 0.6, x 0.05, KE 0.006
      N=200 seed 2 (eps 6.7e-4): v 1.7, F_n 4.2, F_t 1.8, x 0.04, KE 0.016
      N=400 seed 1 (eps 5.8e-4): v 4.4, F_n 5.1 (10.0 with the old force
          tolerance, see above), F_t 3.6, x 0.24, KE 0.007
      N=400 seed 2 (eps 5.1e-4): v 7.1, F_n 6.8, F_t 1.4, x 2.0, KE 0.02
      --self-test --dim 3 (fcc stand-in, N=200, the reference as engine):
          v 0.7, F_n 2.4, F_t 1.0
      contact status: 1-10 borderline mismatches in 16000-35000
      contact-records, none real; check [1] (reference vs LAMMPS) at most
      0.02 of its 1e-9 relative tolerance (v: 1.5e-13), and [2] engine =
      reference to 6e-13 in v.
      The reference alone, LAMMPS's law with one change at a time: N=200
      seed 1: (a) v 2.4, F_n 2.9; (b) v 1.6, F_n 1.4; (e) 1e-8; (d) v 72.
      N=400 seed 2: (a) v 1.1; (b) v 0.4; (a) and (b) together v 7.1 at
      step 300 -- the engine/LAMMPS figure, from a jump where a contact
      changes status a step apart (the reference reproduces it, so it is
      the law, not the engine).
  Choice of K: the worst engine/LAMMPS difference is ~7 eps (3D N=400 seed
  2, v; 2D: 5 eps, from (d)); K = 10 leaves a factor 1.4 there, 2-6 in the
  other runs. The default runs (2D N=256, 3D N=200, seed 1) are
  deterministic, so CI does not see the spread. A deliberate error in one
  code fails the check (exit 1): 3D N=200 seed 1, the engine with kt x 1.05:
  v 57 x the tolerance, x 3.3; gamma_n x 1.05: v 14, x 1.4; mu x 1.05: v 36;
  gamma_t x 1.1: v 69. 2D N=256 (engine): kt x 1.05: v 1.6; mu x 1.05:
  v 2.7; gamma_t x 1.1: v 8.2; but gamma_n x 1.05 PASSES (v 0.78, F_n 0.43;
  0.49 with the old tolerance): the earlier claim that K = 10 fails a 5 %
  gamma_n error held for the reference against LAMMPS, not for the engine,
  whose (d) difference already uses half of the velocity tolerance; with
  --match-start 1 it fails, just (v 1.0). The
  velocities catch the errors; forces stay below their tolerance (0.3-0.8),
  which follows the trajectory difference. A real bug (a wrong sign, a
  missing factor 2, a missing term) gives differences ~1 in these units.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "scripts", "lammps"))

try:
    import numpy as np
except ImportError:  # the scripts must work on a fresh machine
    if subprocess.run([sys.executable, "-m", "pip", "install", "-q", "numpy"]).returncode != 0:
        # Debian's system Python refuses pip (PEP 668): use the distribution's numpy
        subprocess.run(["apt-get", "install", "-y", "-qq", "python3-numpy"], check=True)
    import numpy as np

import lammpsio as L  # noqa: E402
import refdem  # noqa: E402


# ---------------------------------------------------------------------------
# Engine
# ---------------------------------------------------------------------------

def dem_binary(explicit: str | None) -> str:
    if explicit:
        return explicit
    exe = os.path.join(ROOT, "target", "release", "dem")
    target = os.environ.get("CARGO_TARGET_DIR")
    if target:
        exe = os.path.join(target, "release", "dem")
    if not os.path.exists(exe) or os.environ.get("CROSSCHECK_BUILD", "1") == "1":
        subprocess.run(["cargo", "build", "--release", "-p", "granular-dem", "--bin", "dem"],
                       cwd=ROOT, check=True)
    return exe


def engine_records(dem: str, packing: str, steps: int, every: int, out: str, dim: int = 2) -> list[dict]:
    subprocess.run([dem, "trajectory", "--packing", packing, "--steps", str(steps),
                    "--every", str(every), "--fixed-walls", "--out", out], check=True)
    with open(out) as f:
        d = json.load(f)
    recs = []
    for r in d["records"]:
        c = r["contacts"]
        i = np.asarray(c["i"], int); j = np.asarray(c["j"], int)
        fn = np.asarray(c["normal_force"], float); ft = np.asarray(c["tangential_force"], float)
        if dim == 3:   # the tangential force vector on i, 3 per contact
            ft = ft.reshape(-1, 3)
        if len(i) and np.any(i >= j):
            raise SystemExit("engine trajectory: contacts must have i < j")
        o = np.lexsort((j, i))
        recs.append({"step": int(r["step"]), "time": float(r["time"]),
                     "position": np.asarray(r["position"], float).reshape(-1, dim),
                     "velocity": np.asarray(r["velocity"], float).reshape(-1, dim),
                     "angular_velocity": (np.asarray(r["angular_velocity"], float) if dim == 2 else
                                          np.asarray(r["angular_velocity"], float).reshape(-1, 3)),
                     "kinetic_energy": float(r["kinetic_energy"]),
                     "contacts": {"i": i[o], "j": j[o], "normal_force": fn[o], "tangential_force": ft[o]}})
    return recs


def reference_records(p: L.Packing, steps: int, every: int, **kw) -> list[dict]:
    """The numpy reference, in the same record layout (forces of the last
    evaluation, i.e. with half-step velocities, like the engine)."""
    R = refdem.RefDEM(p, **kw)
    recs = []
    for s in range(0, steps + 1, every):
        R.run(s - R.step)
        c = R.last
        recs.append({"step": s, "time": s * p.params["dt"], "position": R.x.copy(),
                     "velocity": R.v.copy(), "angular_velocity": R.w.copy(),
                     "force": R.f.copy(), "torque": R.tq.copy(),
                     "contacts": {"i": c["i"], "j": c["j"], "normal_force": c["fn"],
                                  "tangential_force": c["ft"]}})
    return recs


# ---------------------------------------------------------------------------
# LAMMPS force convention
# ---------------------------------------------------------------------------

def lammps_forces_at_half_step(p: L.Packing, rec: dict) -> None:
    """Convert LAMMPS's pair/local forces (re-evaluated with the full-step
    velocities v(t)) to those of the step's force evaluation, which used the
    half-step velocities v(t - dt/2) = v(t) - dt/2 f/m (f, the total force on
    each grain, is dumped too). The stored spring xi is what single() used:
    F_t(full) = -kt xi - gamma_t v_t(full), so F_t(half) = F_t(full) +
    gamma_t (v_t(full) - v_t(half)); the spring had been shortened during the
    step so that this is the capped force when the contact slid. When
    single() itself capped (sliding at the dump) xi is not recoverable: in
    2D the sliding force mu F_n(half) with F_t(full)'s sign is used; in 3D
    single() gives the direction u of its trial force T = F_t(half) - g,
    g = gamma_t (v_t(full) - v_t(half)), and F_t(half) = s u + g with s > 0
    such that |F_t(half)| = mu F_n(half) (the same rule: exact when the
    contact slid during the step too). The overlap factor is not applied
    (LAMMPS's own kinematics). In 3D the springs keep their direction
    between the force evaluation and the dump (same positions, same normal).
    Modifies rec["contacts"] in place."""
    pr = p.params
    dt = pr["dt"]
    c = rec["contacts"]
    i, j = c["i"], c["j"]
    if len(i) == 0:
        return
    m, I, r = p.mass, p.inertia, p.radius
    x = rec["position"]
    d = x[i] - x[j]
    dist = np.linalg.norm(d, axis=1)
    n = d / dist[:, None]
    delta = r[i] + r[j] - dist
    if p.dim == 2:
        vh = rec["velocity"] - 0.5 * dt * rec["force"] / m[:, None]
        wh = rec["angular_velocity"] - 0.5 * dt * rec["torque"] / I
        t = np.stack([-n[:, 1], n[:, 0]], 1)

        def kin(v, w):
            vr = v[i] - v[j]
            return (vr * n).sum(1), (vr * t).sum(1) - r[i] * w[i] - r[j] * w[j]
    else:
        vh = rec["velocity"] - 0.5 * dt * rec["force"] / m[:, None]
        wh = rec["angular_velocity"] - 0.5 * dt * rec["torque"] / I[:, None]

        def kin(v, w):
            vr = v[i] - v[j]
            vn = (vr * n).sum(1)
            wr = r[i][:, None] * w[i] + r[j][:, None] * w[j]
            return vn, vr - n * vn[:, None] - np.cross(wr, n)

    vn_f, vt_f = kin(rec["velocity"], rec["angular_velocity"])
    vn_h, vt_h = kin(vh, wh)
    fn_h = np.maximum(0.0, pr["kn"] * delta - pr["gamma_n"] * vn_h)
    fn_f = np.maximum(0.0, pr["kn"] * delta - pr["gamma_n"] * vn_f)
    ft_f = c["tangential_force"]
    g = pr["gamma_t"] * (vt_f - vt_h)
    ft_h = ft_f + g
    if p.dim == 2:
        capped = np.abs(ft_f) >= pr["mu"] * fn_f * (1 - 1e-9)
        ft_h = np.where(capped, np.sign(ft_f) * pr["mu"] * fn_h, ft_h)
        dvt = np.abs(vt_f - vt_h)
    else:
        fs = np.linalg.norm(ft_f, axis=1)
        capped = fs >= pr["mu"] * fn_f * (1 - 1e-9)
        u = ft_f / np.where(fs > 0, fs, 1.0)[:, None]
        ug = (u * g).sum(1)
        cap = pr["mu"] * fn_h
        s_ = -ug + np.sqrt(np.maximum(0.0, ug ** 2 - (g * g).sum(1) + cap ** 2))
        ft_h = np.where(capped[:, None], s_[:, None] * u + g, ft_h)
        dvt = np.linalg.norm(vt_f - vt_h, axis=1)
    # Sliding at the dump: F_t(half) is the value above if the contact also
    # slid during the step; if it did not, |F_t(half)| lies in the window
    # (mu F_n(full) - gamma_t |dv_t|, mu F_n(half)) below the cap. The window's
    # width is the uncertainty of the converted value.
    unc = pr["gamma_t"] * dvt + pr["mu"] * np.abs(fn_h - fn_f)
    c["normal_force"] = fn_h
    c["tangential_force"] = ft_h
    c["ft_uncertainty"] = np.where(capped, unc, 0.0)


# ---------------------------------------------------------------------------
# Comparison
# ---------------------------------------------------------------------------

def kinetic_energy(p: L.Packing, rec: dict) -> float:
    w = rec["angular_velocity"]
    w2 = w ** 2 if w.ndim == 1 else (w ** 2).sum(1)
    return float(0.5 * (p.mass * (rec["velocity"] ** 2).sum(1)).sum()
                 + 0.5 * (p.inertia * w2).sum())


def contact_rates(p: L.Packing, rec: dict, i, j):
    """Normal rate v_n and tangential rate v_t (2D: along t = (-n_y, n_x); 3D:
    the vector) of pairs i, j in a record, LAMMPS's kinematics (no overlap
    factor), with the record's (full-step) velocities."""
    x, v, w, r = rec["position"], rec["velocity"], rec["angular_velocity"], p.radius
    d = x[i] - x[j]
    n = d / np.linalg.norm(d, axis=1)[:, None]
    vr = v[i] - v[j]
    vn = (vr * n).sum(1)
    if p.dim == 2:
        return vn, -n[:, 1] * vr[:, 0] + n[:, 0] * vr[:, 1] - r[i] * w[i] - r[j] * w[j]
    wr = r[i][:, None] * w[i] + r[j][:, None] * w[j]
    return vn, vr - n * vn[:, None] - np.cross(wr, n)


def tmag(ft):
    """|F_t|: the component's magnitude in 2D, the vector's norm in 3D."""
    return np.abs(ft) if ft.ndim == 1 else np.linalg.norm(ft, axis=1)


def status(fn, ft, mu, tol=1e-9):
    return np.where(tmag(ft) >= mu * fn * (1 - tol), "S", "C")


def compare(p: L.Packing, A: list[dict], B: list[dict], names=("engine", "LAMMPS"),
            k_tol: float = 10.0, eps: float | None = None, verbose=True,
            skip_forces_at: tuple = (), skip_velocities_at: tuple = ()) -> dict:
    """Compare two runs record by record. Returns a summary dict with the
    normalized maxima and `ok`. Contact forces and status are not compared at
    the steps in `skip_forces_at` (positions and velocities still are),
    velocities and kinetic energy not at those in `skip_velocities_at`."""
    mu = p.params["mu"]; kn = p.params["kn"]
    bsteps = {r["step"]: r for r in B}
    pairs = [(a, bsteps[a["step"]]) for a in A if a["step"] in bsteps]
    if not pairs:
        raise SystemExit(f"no common steps between {names[0]} and {names[1]}")
    r_min = p.radius.min()
    x0 = pairs[0][1]["position"]
    motion = max(np.abs(b["position"] - x0).max() for _, b in pairs)
    rw = p.radius if p.dim == 2 else p.radius[:, None]   # r w, a velocity
    vmax = max(max(np.abs(b["velocity"]).max(), np.abs(b["angular_velocity"] * rw).max())
               for _, b in pairs)
    ke = [(kinetic_energy(p, a), kinetic_energy(p, b)) for a, b in pairs]
    kemax = max(max(k) for k in ke)
    fnb = np.concatenate([b["contacts"]["normal_force"] for _, b in pairs])
    fn_mean = float(fnb.mean()) if len(fnb) else 1.0
    if eps is None:
        # largest overlap ratio delta/(r_i + r_j) seen in the run (either code)
        eps = 0.0
        for a, b in pairs:
            for rec in (a, b):
                c = rec["contacts"]
                if len(c["i"]):
                    dd = rec["position"][c["i"]] - rec["position"][c["j"]]
                    rs = p.radius[c["i"]] + p.radius[c["j"]]
                    eps = max(eps, float(((rs - np.linalg.norm(dd, axis=1)) / rs).max()))
    tol_rel = k_tol * eps
    tol = {"x": tol_rel * motion + 1e-9 * r_min, "v": tol_rel * vmax + 1e-12,
           "ke": tol_rel * kemax + 1e-15}

    rows = []
    worst = {"x": 0.0, "v": 0.0, "ke": 0.0, "fn": 0.0, "ft": 0.0}
    bad_status = 0; borderline = 0; n_cont = 0; n_unc = 0
    for (a, b), (kea, keb) in zip(pairs, ke):
        dx = np.abs(a["position"] - b["position"]).max()
        dv = max(np.abs(a["velocity"] - b["velocity"]).max(),
                 np.abs((a["angular_velocity"] - b["angular_velocity"]) * rw).max())
        dke = abs(kea - keb)
        if a["step"] in skip_velocities_at:
            dv = dke = 0.0
        # the law difference, plus the stiffness times the trajectory
        # difference found at this record (|d delta| <= 2 dx); per contact
        # below, the damping times its own difference of v_n, v_t
        tol["f"] = tol_rel * fn_mean + 2 * kn * dx + 1e-12 * fn_mean
        ca, cb = a["contacts"], b["contacts"]
        if a["step"] in skip_forces_at:
            ca = cb = {"i": np.zeros(0, int), "j": np.zeros(0, int), "normal_force": np.zeros(0),
                       "tangential_force": np.zeros(0) if p.dim == 2 else np.zeros((0, 3))}
        ka = {(int(x), int(y)): k for k, (x, y) in enumerate(zip(ca["i"], ca["j"]))}
        kb = {(int(x), int(y)): k for k, (x, y) in enumerate(zip(cb["i"], cb["j"]))}
        common = sorted(set(ka) & set(kb))
        only = sorted(set(ka) ^ set(kb))
        ia = np.array([ka[c] for c in common], int); ib = np.array([kb[c] for c in common], int)
        dfn = np.abs(ca["normal_force"][ia] - cb["normal_force"][ib]) if common else np.zeros(0)
        dft = tmag(ca["tangential_force"][ia] - cb["tangential_force"][ib]) if common else np.zeros(0)
        # minus the uncertainty of converted LAMMPS values (see lammps_forces_at_half_step)
        unc = np.zeros(len(common))
        for cc, ii in ((ca, ia), (cb, ib)):
            if "ft_uncertainty" in cc and len(common):
                unc = unc + cc["ft_uncertainty"][ii]
        dft_eff = np.maximum(0.0, dft - unc)
        n_unc += int((unc > 0).sum())
        # damping: F_n and F_t move with gamma times the contact's own rates,
        # which the trajectory difference changes
        if common:
            ci = np.array([c[0] for c in common], int); cj = np.array([c[1] for c in common], int)
            vna, vta = contact_rates(p, a, ci, cj)
            vnb, vtb = contact_rates(p, b, ci, cj)
            damp_n = p.params["gamma_n"] * np.abs(vna - vnb)
            damp_t = p.params["gamma_t"] * tmag(vta - vtb)
        else:
            damp_n = damp_t = np.zeros(0)
        tol_fn = tol["f"] + damp_n
        tol_ft = tol["f"] + damp_t
        # status: closed / sliding among the common pairs, open for the others
        sa = status(ca["normal_force"][ia], ca["tangential_force"][ia], mu) if common else []
        sb = status(cb["normal_force"][ib], cb["tangential_force"][ib], mu) if common else []
        n_cont += len(set(ka) | set(kb))
        for k, (u, w) in enumerate(zip(sa, sb)):
            if u != w:
                # borderline if |F_t| is within the force tolerance of mu F_n in both codes
                fa = ca["normal_force"][ia[k]]; fb_ = cb["normal_force"][ib[k]]
                gap = max(abs(float(tmag(ca["tangential_force"][ia[k]][None])[0]) - mu * fa),
                          abs(float(tmag(cb["tangential_force"][ib[k]][None])[0]) - mu * fb_))
                if gap <= tol["f"] + damp_t[k] + mu * damp_n[k] + unc[k]:
                    borderline += 1
                else:
                    bad_status += 1
        for c in only:
            # a pair touching in one code only: borderline if its overlap (or its
            # normal force) is within tolerance of zero there
            rec, cc, kk = (a, ca, ka) if c in ka else (b, cb, kb)
            q = kk[c]
            dd = np.linalg.norm(rec["position"][c[0]] - rec["position"][c[1]])
            ov = p.radius[c[0]] + p.radius[c[1]] - dd
            if ov * kn <= tol["f"] or cc["normal_force"][q] <= tol["f"]:
                borderline += 1
            else:
                bad_status += 1
        row = dict(step=a["step"], dx=dx / r_min, dv=dv, dke=dke / max(kemax, 1e-300),
                   ncontacts=(len(ka), len(kb)), only=len(only),
                   dfn=float(dfn.max()) / fn_mean if len(dfn) else 0.0,
                   dft=float(dft.max()) / fn_mean if len(dft) else 0.0,
                   tolf=tol["f"] / fn_mean)
        rows.append(row)
        worst["x"] = max(worst["x"], dx / tol["x"]); worst["v"] = max(worst["v"], dv / tol["v"])
        worst["ke"] = max(worst["ke"], dke / tol["ke"])
        worst["fn"] = max(worst["fn"], float((dfn / tol_fn).max()) if len(dfn) else 0.0)
        worst["ft"] = max(worst["ft"], float((dft_eff / tol_ft).max()) if len(dft) else 0.0)
    ok = all(v <= 1.0 for v in worst.values()) and bad_status == 0
    if verbose:
        print(f"\n=== {names[0]} vs {names[1]}: {len(pairs)} common records, steps "
              f"{pairs[0][0]['step']}..{pairs[-1][0]['step']}")
        print(f"  scales: r_min={r_min:.4g}  max displacement={motion:.3g} ({motion / r_min:.3g} r_min)"
              f"  max|v|={vmax:.3g}  max KE={kemax:.3g}  <F_n>={fn_mean:.3g}")
        print(f"  eps = max delta/(r_i+r_j) = {eps:.3g};  K = {k_tol:g};  tolerance K*eps = {tol_rel:.3g}")
        print(f"  {'step':>6} {'dx/r_min':>10} {'max dv':>10} {'dKE/KEmax':>10} "
              f"{'dFn/<Fn>':>10} {'dFt/<Fn>':>10} {'tolF/<Fn>':>10} {'contacts':>11} {'unmatched':>9}")
        for rw in rows:
            print(f"  {rw['step']:>6} {rw['dx']:10.3e} {rw['dv']:10.3e} {rw['dke']:10.3e} "
                  f"{rw['dfn']:10.3e} {rw['dft']:10.3e} {rw['tolf']:10.3e} {rw['ncontacts'][0]:>5}/{rw['ncontacts'][1]:<5} {rw['only']:>9}")
        print("  worst difference / tolerance:  " +
              "  ".join(f"{k}={v:.3g}" for k, v in worst.items()))
        if n_unc:
            print(f"  {n_unc} contact-records slid at a LAMMPS dump: F_t converted to the half step "
                  "within a known window (subtracted from dFt before the tolerance test)")
        print(f"  contact status: {n_cont} contact-records, {borderline} borderline mismatches, "
              f"{bad_status} real mismatches")
        print(f"  => {'AGREE' if ok else 'DISAGREE'}")
    return dict(ok=ok, worst=worst, eps=eps, rows=rows, bad_status=bad_status, borderline=borderline)


def lammps_records(p: L.Packing, steps: int, every: int, workdir: str) -> list[dict]:
    """Run in.crosscheck.lmp and return its records with the contact forces
    converted to the half step (lammps_forces_at_half_step)."""
    lam = L.lammps_crosscheck_run(p, steps, every, workdir)
    atoms = L.read_dump(os.path.join(workdir, "atoms.dump"))
    for rec, (_, at) in zip(lam, atoms):
        # total force and torque of the step's force evaluation, for the conversion
        if p.dim == 2:
            rec["force"] = np.stack([at["fx"], at["fy"]], 1)
            rec["torque"] = at["tqz"].copy()
        else:
            rec["force"] = np.stack([at["fx"], at["fy"], at["fz"]], 1)
            rec["torque"] = np.stack([at["tqx"], at["tqy"], at["tqz"]], 1)
        if rec["step"] > 0:   # step 0: the set-up evaluation used v(0) itself
            lammps_forces_at_half_step(p, rec)
    return lam


# ---------------------------------------------------------------------------
# Wall law check
# ---------------------------------------------------------------------------

def wall_law_check(workdir: str, dem: str | None = None, dim: int = 2) -> tuple[bool, bool]:
    """2D: four spinning disks thrown at the four walls of an otherwise empty
    box, one at rest touching a wall, one resting in a wall corner; 3D: six
    spinning spheres thrown at the six walls, one at rest touching a wall,
    one in a corner of three walls. LAMMPS (fix wall/gran granular hooke,
    velocity damping, mu = 0, limit_damping) must reproduce the engine's wall
    law F = max(0, kn (r - d) - gamma_n v_n) (the numpy reference) to
    rounding -- the rebound (elastic + damped, with the clipping of
    attractive damping at the end of the contact) and the spin, which a
    frictionless wall cannot change. With `dem`, the engine runs the same
    grains too. Returns (LAMMPS ok, engine ok)."""
    if dim == 2:
        r = np.array([0.05, 0.04, 0.06, 0.045, 0.05, 0.05])
        x = np.array([[0.2, 0.5], [0.8, 0.5], [0.5, 0.2], [0.5, 0.8], [0.3, 0.0505], [0.949, 0.951]])
        v = np.array([[-1.0, 0.1], [0.7, -0.05], [0.02, -0.9], [0.0, 1.2], [0.0, 0.0], [0.0, 0.0]])
        w = np.array([20.0, -10.0, 5.0, 0.0, 3.0, 0.0])
        duration = 0.25
    else:
        # thrown from 0.03 off their wall (the 3D time step is ~4x shorter)
        r = np.array([0.05, 0.04, 0.06, 0.045, 0.055, 0.05, 0.05, 0.05])
        x = np.array([[0.08, 0.5, 0.5], [0.93, 0.3, 0.5], [0.3, 0.09, 0.3], [0.7, 0.925, 0.7],
                      [0.5, 0.7, 0.085], [0.3, 0.3, 0.92], [0.7, 0.3, 0.0495], [0.951, 0.951, 0.9505]])
        v = np.array([[-1.0, 0.1, 0.05], [0.7, -0.05, 0.1], [0.02, -0.9, 0.0], [0.0, 1.2, -0.1],
                      [0.1, 0.0, -0.8], [0.0, 0.05, 1.1], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
        w = np.array([[20.0, -5.0, 3.0], [-10.0, 0.0, 4.0], [5.0, 5.0, 5.0], [0.0, 0.0, 0.0],
                      [-3.0, 8.0, 0.0], [0.0, 0.0, -12.0], [3.0, -2.0, 1.0], [0.0, 0.0, 0.0]])
        duration = 0.08
    params = L.default_params(r, dim=dim)
    params["mu"] = 0.25
    walls = np.array([0.0, 1.0] * dim)
    p = L.Packing(params=params, walls=walls, wall_vel=np.zeros(2 * dim),
                  radius=r, x=x, v=v, w=w, raw={"dim": dim})
    thrown = np.abs(v).max(1) > 0.5
    steps = int(duration / params["dt"])
    every = steps // 10
    lam = L.lammps_crosscheck_run(p, steps, every, os.path.join(workdir, "wall_law"))
    ref = reference_records(p, steps, every, overlap_factor=False, lever="contact")
    err = max(np.abs(a["position"] - b["position"]).max() for a, b in zip(ref, lam)) / r.min()
    errv = max(np.abs(a["velocity"] - b["velocity"]).max() for a, b in zip(ref, lam))
    spin = np.abs(lam[-1]["angular_velocity"] - w).max()
    bounced = np.sign(lam[-1]["velocity"][thrown]) != np.sign(v[thrown])
    rebound = np.all(bounced[np.abs(v[thrown]) > 0.5])
    ok = err < 1e-9 and errv < 1e-9 and spin == 0.0 and rebound
    print(f"wall law check ({dim}D, LAMMPS fix wall/gran vs max(0, kn(r-d) - gamma_n v_n)): "
          f"max dx/r_min={err:.2e}, max dv={errv:.2e}, spin change={spin:.1e}, "
          f"all thrown grains rebounded={bool(rebound)}: {'OK' if ok else 'FAILED'}")
    if dem and ok:
        # the same grains through the engine (fixed walls): its wall law
        # against LAMMPS's directly (no grain-grain contact here, so the
        # overlap factor and lever arm play no part: agreement to rounding)
        path = os.path.join(workdir, "wall_law", "packing.json")
        L.save_packing(p, path)
        eng = engine_records(dem, path, steps, every, os.path.join(workdir, "wall_law", "engine_traj.json"),
                             dim=dim)
        bs = {r["step"]: r for r in lam}
        common = [(a, bs[a["step"]]) for a in eng if a["step"] in bs]
        e_x = max(np.abs(a["position"] - b["position"]).max() for a, b in common) / r.min()
        e_v = max(np.abs(a["velocity"] - b["velocity"]).max() for a, b in common)
        e_w = max(np.abs(a["angular_velocity"] - b["angular_velocity"]).max() for a, b in common)
        ok_e = len(common) == len(lam) and e_x < 1e-9 and e_v < 1e-9 and e_w < 1e-12
        print(f"wall law, engine vs LAMMPS: max dx/r_min={e_x:.2e}, max dv={e_v:.2e}, "
              f"max dw={e_w:.1e}: {'OK' if ok_e else 'DIFFERENT'}")
        return ok, ok_e
    return ok, True


# ---------------------------------------------------------------------------

def perturbed(p: L.Packing, amplitude: float, seed: int) -> L.Packing:
    """The packing's velocities plus a small random perturbation (uniform in
    [-a, a] per component, centre-of-mass motion removed; spins a/r), so that
    there is motion, sliding and contact changes to compare."""
    rng = np.random.default_rng(seed)
    q = L.Packing(params=dict(p.params), walls=p.walls.copy(), wall_vel=np.zeros(2 * p.dim),
                  radius=p.radius.copy(), x=p.x.copy(), v=p.v.copy(), w=p.w.copy(),
                  time=p.time, raw=p.raw)
    dv = rng.uniform(-amplitude, amplitude, q.v.shape)
    dv -= (q.mass[:, None] * dv).sum(0) / q.mass.sum()
    q.v = q.v + dv
    if p.dim == 2:
        q.w = q.w + rng.uniform(-amplitude, amplitude, q.n) / q.radius
    else:
        q.w = q.w + rng.uniform(-amplitude, amplitude, (q.n, 3)) / q.radius[:, None]
    return q


def engine_start_matching_lammps(p: L.Packing, max_iter: int = 50) -> tuple[L.Packing, float]:
    """Initial velocities for the engine that remove the t = 0 convention (d).
    LAMMPS's set-up force evaluation gives F_t = 0 where the trial force
    -gamma_t v_t(0) exceeds mu F_n with a zero spring, the engine's gives
    mu F_n (both leave the springs at zero). The convention only enters the
    first half kick, v(dt/2) = v(0) + dt/2 f(0)/m (and the same for w). So the
    engine is started from v'(0), w'(0) such that its own half-step velocities
    are those of its law with LAMMPS's convention,
        v'(0) + dt/2 f_E(v'(0))/m = v(0) + dt/2 f_Q(v(0))/m,
    solved by fixed-point iteration: f_E (engine law and convention: capped,
    continuous in v') depends on v' only through the damping, a contraction
    by ~gamma dt/m ~ 1e-2 per iteration. f_E and f_Q are the numpy
    reference's set-up forces with model.md's kinematics and the engine's or
    LAMMPS's convention (check [2] shows that the reference is the engine to
    rounding, step-0 forces included). From the first step on, the engine
    then runs exactly what it would from v(0) with LAMMPS's convention; its
    step-0 record holds v'(0). (Correcting LAMMPS's start instead does not
    work: its set-up force jumps from mu F_n to 0 at the cap, and a contact
    near the cap has no consistent v'.) Returns the packing and the residual
    mismatch of the half-step velocities (max over grains of |dv|, |r dw|)."""
    dt = p.params["dt"]
    m = p.mass[:, None]
    I = p.inertia if p.dim == 2 else p.inertia[:, None]
    rr = p.radius if p.dim == 2 else p.radius[:, None]
    model = dict(overlap_factor=True, lever="radius")
    Q = refdem.RefDEM(p, lammps_setup_quirk=True, **model)
    v_half = p.v + 0.5 * dt * Q.f / m
    w_half = p.w + 0.5 * dt * Q.tq / I
    q = L.Packing(params=dict(p.params), walls=p.walls.copy(), wall_vel=p.wall_vel.copy(),
                  radius=p.radius.copy(), x=p.x.copy(), v=p.v.copy(), w=p.w.copy(), time=p.time, raw=p.raw)
    res = math.inf
    for _ in range(max_iter):
        E = refdem.RefDEM(q, lammps_setup_quirk=False, restore_springs_at_setup=True, **model)
        v = v_half - 0.5 * dt * E.f / m
        w = w_half - 0.5 * dt * E.tq / I
        # the mismatch of the current start: its half-step velocities minus the target
        res = max(np.abs(v - q.v).max(), (np.abs(w - q.w) * rr).max())
        if res <= 1e-17 * max(np.abs(v_half).max(), 1e-300):
            break
        q.v, q.w = v, w
    return q, res


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dim", type=int, choices=(2, 3), default=2,
                    help="2: disks (dem prepare), 3: spheres (dem prepare --dim 3 --t-start -5); "
                         "a --packing gives its own")
    ap.add_argument("--n", type=int, default=None, help="grains (default 256 in 2D, 200 in 3D)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--packing", help="use this packing (2D or 3D) instead of `dem prepare`")
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--every", type=int, default=100)
    ap.add_argument("--mu", type=float, default=0.25)
    ap.add_argument("--perturb", type=float, default=0.02,
                    help="amplitude of the random velocity perturbation (0: none)")
    ap.add_argument("--perturb-seed", type=int, default=7)
    ap.add_argument("--squeeze", type=float, default=0.0,
                    help="move every (fixed) wall inward by this many r_min at t=0: a "
                         "pressure wave from rest, without velocity perturbation")
    ap.add_argument("--k-tol", type=float, default=10.0, help="safety factor K of the tolerances")
    ap.add_argument("--match-start", type=int, choices=(0, 1), default=None,
                    help="1: start the engine from velocities that remove the t=0 convention (d) "
                         "(see engine_start_matching_lammps); default 1 in 3D, 0 in 2D")
    ap.add_argument("--dem", help="path of the dem binary (default: build it)")
    ap.add_argument("--workdir", default=os.path.join(ROOT, "out", "crosscheck"))
    ap.add_argument("--self-test", action="store_true",
                    help="no engine: synthetic packing, the numpy reference stands in for it")
    ap.add_argument("--engine-scale", action="append", default=[], metavar="NAME=FACTOR",
                    help="deliberate error: multiply the engine's parameter NAME (kn, kt, gamma_n, "
                         "gamma_t, mu) by FACTOR; the check must then fail (exit 1)")
    a = ap.parse_args()
    os.makedirs(a.workdir, exist_ok=True)
    if a.packing:
        with open(a.packing) as f:
            dim = int(json.load(f).get("dim", 2))
    else:
        dim = a.dim
    n = a.n if a.n is not None else (256 if dim == 2 else 200)
    # 3D files get their own names, so that 2D and 3D runs share a workdir
    tag = "" if dim == 2 else "3d_"

    print(f"LAMMPS: {L.lammps_binary()}")
    lmp_ok, eng_ok = wall_law_check(a.workdir, None if a.self_test else dem_binary(a.dem), dim=dim)
    if not lmp_ok:
        sys.exit(2)
    if not eng_ok:
        print("the engine's wall law differs from LAMMPS's")
        sys.exit(1)

    # --- the packing
    if a.packing:
        base = L.load_packing(a.packing)
    elif a.self_test:
        path = os.path.join(a.workdir, f"selftest_packing_{tag}n{n}_s{a.seed}.json")
        if not os.path.exists(path):
            L.save_packing(refdem.relaxed_test_packing(n, seed=a.seed, dim=dim), path)
        base = L.load_packing(path)
    else:
        dem = dem_binary(a.dem)
        path = os.path.join(a.workdir, f"packing_{tag}n{n}_s{a.seed}.json")
        if not os.path.exists(path):
            # 3D: the short preparation (t from -5; the full one from -50
            # takes about an hour at these N); the check needs a jammed
            # packing, not a perfectly settled one
            extra = [] if dim == 2 else ["--dim", "3", "--t-start", "-5"]
            subprocess.run([dem, "prepare", "--n", str(n), "--seed", str(a.seed), "--out", path] + extra,
                           check=True)
        base = L.load_packing(path)
    p = perturbed(base, a.perturb, a.perturb_seed) if a.perturb > 0 else base
    p.params["mu"] = a.mu
    if a.squeeze:
        p.walls = p.walls + np.array([1, -1] * dim) * a.squeeze * p.radius.min()
    run_path = os.path.join(a.workdir, f"run_packing{'' if dim == 2 else '_3d'}.json")
    L.save_packing(p, run_path)
    print(f"packing: {dim}D, N={p.n}, walls={np.round(p.walls, 5).tolist()}, dt={p.params['dt']:.4g}, "
          f"mu={p.params['mu']}, gamma_n={p.params['gamma_n']:.4g}, {a.steps} steps, dump every {a.every}")

    # --- LAMMPS
    lam_dir = os.path.join(a.workdir, "lammps" if dim == 2 else "lammps3d")
    lam = lammps_records(p, a.steps, a.every, lam_dir)
    ref_lmp = reference_records(p, a.steps, a.every, overlap_factor=False, lever="contact")
    print("\n[1] LAMMPS set-up check: LAMMPS vs the numpy reference with LAMMPS's kinematics "
          "(must agree to rounding)")
    chk = compare(p, ref_lmp, lam, names=("reference(LAMMPS law)", "LAMMPS"), k_tol=1.0, eps=1e-9)
    if not chk["ok"]:
        print("LAMMPS does not reproduce the intended law: fix scripts/lammps before comparing")
        sys.exit(2)

    # --- engine (optionally with a deliberate parameter error)
    pe = p
    if a.engine_scale:
        pe = L.Packing(params=dict(p.params), walls=p.walls, wall_vel=p.wall_vel, radius=p.radius,
                       x=p.x, v=p.v, w=p.w, time=p.time, raw=p.raw)
        for item in a.engine_scale:
            name, _, factor = item.partition("=")
            if name not in ("kn", "kt", "gamma_n", "gamma_t", "mu"):
                raise SystemExit(f"--engine-scale {item}: kn, kt, gamma_n, gamma_t or mu")
            pe.params[name] *= float(factor)
        print(f"\n(deliberate error: the engine runs with {', '.join(a.engine_scale)})")
    match_start = bool(a.match_start if a.match_start is not None else dim == 3)
    if match_start and (np.any(pe.v != 0) or np.any(pe.w != 0)):
        pe, res = engine_start_matching_lammps(pe)
        dv0 = max(np.abs(pe.v - p.v).max(), np.abs(pe.w - p.w).max() * p.radius.max())
        print(f"\nthe engine starts from v'(0) (t=0 convention (d) removed): max|v'(0) - v(0)| = {dv0:.3g}, "
              f"residual mismatch of v(dt/2) {res:.2g}; step 0 velocities and forces are not compared")
    frame = "engine"   # 3D: the engine's tangent-plane rule (math.rs tangent_rotate)
    if a.self_test:
        print("\n(self-test: the numpy reference with model.md's kinematics stands in for the engine)")
        eng = reference_records(pe, a.steps, a.every, overlap_factor=True, lever="radius",
                                lammps_setup_quirk=False, restore_springs_at_setup=True,
                                tangent_frame=frame)
    else:
        dem = dem_binary(a.dem)
        eng_path = run_path
        if pe is not p:   # a deliberate error or the matched start
            eng_path = os.path.join(a.workdir, f"run_packing_engine{'' if dim == 2 else '_3d'}.json")
            L.save_packing(pe, eng_path)
        eng = engine_records(dem, eng_path, a.steps, a.every,
                             os.path.join(a.workdir, f"engine_traj{'' if dim == 2 else '_3d'}.json"), dim=dim)
        for r in eng:
            ke = kinetic_energy(p, r)
            if abs(ke - r["kinetic_energy"]) > 1e-9 * max(ke, 1e-300):
                print(f"note: engine kinetic_energy at step {r['step']} = {r['kinetic_energy']:.6g}, "
                      f"from its velocities {ke:.6g}")
        # Which convention for the initial force evaluation does the engine use?
        # granular-dem (Simulation::evaluate_forces, since 6832226) caps the
        # reported forces but keeps the springs (zero); its first version
        # advanced the springs there and kept the shortened ones.
        setups = (("neither advanced nor shortened", dict(restore_springs_at_setup=True)),
                  ("advanced", dict(advance_springs_at_setup=True)),
                  ("not advanced, shortened where capped", dict(advance_springs_at_setup=False)))
        for label, setup in setups:
            ref_model = reference_records(pe, a.steps, a.every, overlap_factor=True, lever="radius",
                                          lammps_setup_quirk=False, tangent_frame=frame, **setup)
            print("\n[2] engine vs the numpy reference with model.md's kinematics (information): "
                  f"springs {label} in the initial force evaluation")
            # rounding differences grow in a long run: agreement to 1e-6 of the
            # scales is "the same law"; a law difference gives ~eps ~ 1e-3
            r2 = compare(p, eng, ref_model, names=("engine", "reference(model.md)"), k_tol=1.0, eps=1e-6,
                         verbose=False)
            rw = r2["rows"]
            print(f"  max dx/r_min={max(x['dx'] for x in rw):.2e}  max dv={max(x['dv'] for x in rw):.2e}  "
                  f"max dFn/<Fn>={max(x['dfn'] for x in rw):.2e}  max dFt/<Fn>={max(x['dft'] for x in rw):.2e}  "
                  f"status mismatches={r2['bad_status'] + r2['borderline']}"
                  f"  => {'engine = model.md law (to rounding)' if r2['ok'] else 'differs'}")
            if r2["ok"]:
                break

    print("\n[3] engine vs LAMMPS")
    # Step 0 forces are not compared: the initial force evaluation is a
    # convention of each code, see (d) in the docstring; the trajectories are
    # compared from step 0.
    res = compare(p, eng, lam, names=("engine", "LAMMPS"), k_tol=a.k_tol, skip_forces_at=(0,),
                  skip_velocities_at=(0,) if match_start else ())
    sys.exit(0 if res["ok"] else 1)


if __name__ == "__main__":
    main()
