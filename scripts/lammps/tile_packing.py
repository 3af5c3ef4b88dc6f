#!/usr/bin/env python3
"""Make a large benchmark packing from a prepared one: k x k copies side by
side, all lengths scaled by 1/k so that the box keeps its size (model.md:
r_max is chosen so that the packing is about 0.8 across).

Why: `dem prepare` runs the full protocol of model.md section 4 (t from -50
to 0 with dt ~ 0.01 sqrt(m_min/kn)); its cost grows like N^1.5, hours at
N = 16384. A benchmark only needs a dense, loaded, realistic packing.
Scaling lengths by s keeps it in (near) equilibrium under the same wall
force f0: contact forces scale like s (stress f0/L unchanged, contact
spacing s) and so do the overlaps (delta = F/kn), which is what scaling the
positions does. dt and gamma are recomputed from the new masses with the
same dt factor (dt = c sqrt(m_min/kn), gamma = 0.9 sqrt(kn m_mean)). Only
the seams where walls were (a slightly looser layer) differ from a packing
prepared at that N.

Usage: tile_packing.py IN.json K OUT.json
"""
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import numpy as np  # noqa: E402
import lammpsio as L  # noqa: E402


def tile(p: L.Packing, k: int) -> L.Packing:
    xlo, xhi, ylo, yhi = p.walls
    lx, ly = xhi - xlo, yhi - ylo
    rel = p.x - [xlo, ylo]
    xs, vs, ws, rs = [], [], [], []
    for a in range(k):
        for b in range(k):
            xs.append((rel + [a * lx, b * ly]) / k + [xlo, ylo])
            vs.append(p.v / k); ws.append(p.w); rs.append(p.radius / k)
    radius = np.concatenate(rs)
    pr = dict(p.params)
    m_old = pr.get("density", 1.0) * math.pi * p.radius ** 2
    dt_factor = pr["dt"] / math.sqrt(m_old.min() / pr["kn"])
    g_factor = pr["gamma_n"] / math.sqrt(pr["kn"] * m_old.mean())
    m = pr.get("density", 1.0) * math.pi * radius ** 2
    pr["dt"] = dt_factor * math.sqrt(m.min() / pr["kn"])
    pr["gamma_n"] = g_factor * math.sqrt(pr["kn"] * m.mean())
    pr["gamma_t"] = pr["gamma_n"] * p.params["gamma_t"] / p.params["gamma_n"]
    raw = dict(p.raw or {})
    # (no provenance field: the engine's packing reader rejects unknown fields)
    return L.Packing(params=pr, walls=p.walls.copy(), wall_vel=np.zeros(4), radius=radius,
                     x=np.concatenate(xs), v=np.concatenate(vs), w=np.concatenate(ws),
                     time=p.time, raw=raw)


if __name__ == "__main__":
    src, k, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    q = tile(L.load_packing(src), k)
    L.save_packing(q, out)
    print(f"{out}: N={q.n} (tiled {k}x{k} from {src}), dt={q.params['dt']:.4g}")
