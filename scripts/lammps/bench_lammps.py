#!/usr/bin/env python3
"""Time LAMMPS (gran/hooke/history) on a 2D or 3D packing; print ONE JSON line:
{"n", "dim", "procs", "steps", "seconds", "ns_per_particle_step", "skin",
 "gamma_lammps", "mean_m_eff", "contacts_start", "contacts_end",
 "kinetic_energy_end"}.

Usage: bench_lammps.py --packing P [--steps K | --seconds S] [--procs 1|2]
                       [--skin-factor F] [--workdir D]
--seconds S calibrates the step count with a short run so that the timed run
takes about S seconds. "seconds" is LAMMPS's own "Loop time" (the time
stepping loop, without setup, input parsing or neighbour-list construction at
setup), so it compares with the engine's loop-only timing. contacts_* are
the touching grain pairs at the first and last step and kinetic_energy_end
the grains' translational + rotational energy, for checking against `dem
bench` on the same packing that both codes ran the same dynamics (no
blow-up, no lost contacts).
"""
import argparse
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import lammpsio as L  # noqa: E402


def run(p, packing_data, steps, procs, skin, gn, gt, workdir):
    pr = p.params
    log = f"log.bench.{procs}"
    variables = dict(data=packing_data, dim=p.dim, rho=float(pr.get("density", 1.0)), skin=skin,
                     kn=float(pr["kn"]), kt=float(pr["kt"]), gn=gn, gt=gt, mu=float(pr["mu"]),
                     dt=float(pr["dt"]), steps=steps)
    for a, name in enumerate("xyz"[:p.dim]):
        variables[f"{name}lo"] = float(p.walls[2 * a])
        variables[f"{name}hi"] = float(p.walls[2 * a + 1])
    logpath = L.run_lammps(os.path.join(L.HERE, "in.bench.lmp"), variables, workdir,
                           log=log, nprocs=procs)
    loops = L.parse_loop_times(logpath)
    if not loops:
        raise SystemExit(f"no 'Loop time' line in {logpath}")
    sec, nprocs, k, natoms = loops[-1]
    if natoms != p.n:
        raise SystemExit(f"LAMMPS lost atoms: {natoms} != {p.n}")
    thermo = L.parse_thermo(logpath)
    if len(thermo) < 2:
        raise SystemExit(f"no thermo rows at the first and last step in {logpath}")
    return sec, nprocs, k, thermo[0], thermo[-1]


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
        sec = run(p, "packing.data", k0, a.procs, skin, gn, gt, workdir)[0]
        steps = max(k0, int(k0 * a.seconds / max(sec, 1e-6)))
    sec, nprocs, k, first, last = run(p, "packing.data", steps, a.procs, skin, gn, gt, workdir)
    print(json.dumps({"n": p.n, "dim": p.dim, "procs": nprocs, "steps": k, "seconds": sec,
                      "ns_per_particle_step": sec * 1e9 / (k * p.n),
                      "skin": skin, "gamma_lammps": gn, "mean_m_eff": meff,
                      "contacts_start": int(round(first["v_contacts"])),
                      "contacts_end": int(round(last["v_contacts"])),
                      "kinetic_energy_end": last["KinEng"] + last["c_rot"]}))


if __name__ == "__main__":
    main()
