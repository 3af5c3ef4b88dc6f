#!/usr/bin/env python3
"""Time LAMMPS (gran/hooke/history) on a packing; print ONE JSON line:
{"n", "procs", "steps", "seconds", "ns_per_particle_step", "skin", "gamma_lammps"}.

Usage: bench_lammps.py --packing P [--steps K | --seconds S] [--procs 1|2]
                       [--skin-factor F] [--workdir D]
--seconds S calibrates the step count with a short run so that the timed run
takes about S seconds. "seconds" is LAMMPS's own "Loop time" (the time
stepping loop, without setup, input parsing or neighbour-list construction at
setup), so it compares with the engine's loop-only timing.
"""
import argparse
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import lammpsio as L  # noqa: E402


def run(p, packing_data, steps, procs, skin, gn, gt, workdir):
    pr = p.params
    xlo, xhi, ylo, yhi = p.walls
    log = f"log.bench.{procs}"
    variables = dict(data=packing_data, rho=float(pr.get("density", 1.0)), skin=skin,
                     kn=float(pr["kn"]), kt=float(pr["kt"]), gn=gn, gt=gt, mu=float(pr["mu"]),
                     dt=float(pr["dt"]), steps=steps,
                     xlo=float(xlo), xhi=float(xhi), ylo=float(ylo), yhi=float(yhi))
    logpath = L.run_lammps(os.path.join(L.HERE, "in.bench.lmp"), variables, workdir,
                           log=log, nprocs=procs)
    loops = L.parse_loop_times(logpath)
    if not loops:
        raise SystemExit(f"no 'Loop time' line in {logpath}")
    sec, nprocs, k, natoms = loops[-1]
    if natoms != p.n:
        raise SystemExit(f"LAMMPS lost atoms: {natoms} != {p.n}")
    return sec, nprocs, k


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--packing", required=True)
    ap.add_argument("--steps", type=int)
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--procs", type=int, default=1)
    ap.add_argument("--skin-factor", type=float, default=0.3,
                    help="neighbour skin in units of r_max")
    ap.add_argument("--workdir", default=None)
    a = ap.parse_args()

    p = L.load_packing(a.packing)
    workdir = a.workdir or os.path.splitext(os.path.abspath(a.packing))[0] + ".lammps"
    os.makedirs(workdir, exist_ok=True)
    L.write_data_file(p, os.path.join(workdir, "packing.data"))
    meff = L.mean_effective_mass(p)
    gn = p.params["gamma_n"] / meff
    gt = p.params["gamma_t"] / meff
    skin = a.skin_factor * float(p.radius.max())
    steps = a.steps
    if steps is None:
        # calibrate: a short run, then scale to the requested duration
        k0 = max(20, int(2e6 / p.n))
        sec, _, _ = run(p, "packing.data", k0, a.procs, skin, gn, gt, workdir)
        steps = max(k0, int(k0 * a.seconds / max(sec, 1e-6)))
    sec, nprocs, k = run(p, "packing.data", steps, a.procs, skin, gn, gt, workdir)
    print(json.dumps({"n": p.n, "procs": nprocs, "steps": k, "seconds": sec,
                      "ns_per_particle_step": sec * 1e9 / (k * p.n),
                      "skin": skin, "gamma_lammps": gn, "mean_m_eff": meff}))


if __name__ == "__main__":
    main()
