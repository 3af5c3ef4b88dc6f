#!/usr/bin/env python3
"""Make a large benchmark packing from a prepared one: k x k (2D) or
k x k x k (3D) copies side by side, all lengths scaled by 1/k so that the box
keeps its size (model.md: r_max is chosen so that the packing is about 0.8
across).

Why: `dem prepare` runs the full protocol of model.md section 4 (t from -50
to 0 with dt ~ 0.01 sqrt(m_min/kn)); its cost grows like N^1.5, hours at
N = 16384 in 2D or N = 1100 in 3D. A benchmark only needs a dense, loaded,
realistic packing.
Scaling lengths by s = 1/k keeps the contact network and the overlaps
relative to the radii (delta/r), hence the forces F = kn delta scale like s.
In 2D that is the same wall stress f0/L: k copies along a wall, each force
s times smaller; the packing stays in (near) equilibrium under f0. In 3D a
wall carries k^2 copies, so the grains push with k f0: the tiled file's f0
is multiplied by k (k^(dim-2) in general) so that the engine's walls, pushed
with f0 from the file, are in balance (LAMMPS's walls are fixed). dt and
gamma are recomputed from the new masses with the same dt factor (dt = c
sqrt(m_min/kn), gamma = 0.9 sqrt(kn m_mean)); kn, kt, mu unchanged. Only
the seams where walls were differ from a packing prepared at that N.

The seams: a grain that touched a wall has lost it. Plain copies side by
side leave it unbalanced against the holes of the next copy: a looser layer
that rearranges and drains the packing (2D, 4 x 4 copies of a prepared 256:
7284 -> 6650 touching pairs in 2e4 steps with the walls pushed, E_kin up to
2e-4; LAMMPS with fixed walls kept 1941). So every other copy is MIRRORED
across the seam (the default, --no-mirror for plain copies): a grain that
overlapped the wall by d now meets its own mirror image head-on with overlap
2 d, along the wall normal: the seam carries twice the wall force, which an
elastic shift of d/2 per grain relaxes, no rearrangement. `dem settle` for a
short time then lets that shift happen (scripts/bench.sh does both; 2D 4 x 4:
7564 -> 7496 pairs in the settle, then steady).

Usage: tile_packing.py IN.json K OUT.json [--mirror | --no-mirror]
"""
import itertools
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import numpy as np  # noqa: E402
import lammpsio as L  # noqa: E402


def tile(p: L.Packing, k: int, mirror: bool = True) -> L.Packing:
    """k^dim copies, lengths / k; `mirror` (default) reflects every other
    copy along each axis (see the module doc)."""
    dim = p.dim
    lo = p.walls[0::2]
    length = p.walls[1::2] - lo
    rel = p.x - lo
    xs, vs, ws, rs = [], [], [], []
    for cell in itertools.product(range(k), repeat=dim):
        x, v = rel.copy(), p.v.copy()
        w = p.w.copy() if dim == 3 else p.w[:, None].copy()   # 2D: w about z
        for a in range(dim):
            if mirror and cell[a] % 2 == 1:
                # reflection x_a -> L_a - x_a: v_a flips; the spin, an axial
                # vector, keeps its a component and flips the others
                x[:, a] = length[a] - x[:, a]
                v[:, a] = -v[:, a]
                flip = [b for b in range(w.shape[1]) if (b if dim == 3 else 2) != a]
                w[:, flip] = -w[:, flip]
        xs.append((x + np.array(cell) * length) / k + lo)
        vs.append(v / k); ws.append(w if dim == 3 else w[:, 0]); rs.append(p.radius / k)
    radius = np.concatenate(rs)
    pr = dict(p.params)
    rho = pr.get("density", 1.0)
    m_old = rho * L.grain_volume(p.radius, dim)
    dt_factor = pr["dt"] / math.sqrt(m_old.min() / pr["kn"])
    g_factor = pr["gamma_n"] / math.sqrt(pr["kn"] * m_old.mean())
    m = rho * L.grain_volume(radius, dim)
    pr["dt"] = dt_factor * math.sqrt(m.min() / pr["kn"])
    pr["gamma_n"] = g_factor * math.sqrt(pr["kn"] * m.mean())
    pr["gamma_t"] = pr["gamma_n"] * p.params["gamma_t"] / p.params["gamma_n"]
    pr["f0"] = p.params["f0"] * k ** (dim - 2)
    raw = dict(p.raw or {})
    # (no provenance field: the engine's packing reader rejects unknown fields)
    return L.Packing(params=pr, walls=p.walls.copy(), wall_vel=np.zeros(2 * dim), radius=radius,
                     x=np.concatenate(xs), v=np.concatenate(vs), w=np.concatenate(ws),
                     time=p.time, raw=raw)


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    flags = [a for a in sys.argv[1:] if a.startswith("--")]
    if len(args) != 3 or any(f not in ("--mirror", "--no-mirror") for f in flags):
        raise SystemExit(__doc__.rsplit("Usage: ", 1)[1])
    src, k, out = args[0], int(args[1]), args[2]
    mirror = not flags or flags[-1] == "--mirror"
    p = L.load_packing(src)
    q = tile(p, k, mirror)
    L.save_packing(q, out)
    shape = " x ".join([str(k)] * p.dim)
    print(f"{out}: N={q.n} (tiled {shape} from {src}), dt={q.params['dt']:.4g}, f0={q.params['f0']:.4g}")
