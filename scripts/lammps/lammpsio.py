"""LAMMPS side of the benchmark and the cross-check: packings, data files,
running LAMMPS, parsing its logs and dumps.

Python 3.11 standard library + numpy only.

The packing format is the one written by `dem prepare` (see scripts/crosscheck.py
for the field list): a JSON object with "dim", "params", "walls" and "grains",
arrays flattened row-major ([x0, y0, x1, y1, ...]; 3D [x0, y0, z0, ...], and
three angular velocity components per grain).

Conventions shared with the engine (model.md sections 1-2):
  * disks of density rho: mass m = rho*pi*r^2, inertia I = m r^2 / 2;
    spheres (dim 3): m = rho 4/3 pi r^3, I = 2/5 m r^2;
  * walls in the order x_lo, x_hi, y_lo, y_hi (, z_lo, z_hi);
  * contact normal n = (x_i - x_j)/|x_i - x_j| (from j to i); in 2D tangent
    t = (-n_y, n_x) and the tangential force is the signed component along t
    of the force on i, in 3D it is the vector (in the tangent plane);
  * contacts are reported for i < j with 0-based indices in packing order.
LAMMPS atom ids are 1-based: id = index + 1.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import re
import shutil
import subprocess
from dataclasses import dataclass

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))


# ---------------------------------------------------------------------------
# Packings
# ---------------------------------------------------------------------------

@dataclass
class Packing:
    params: dict
    walls: np.ndarray        # [x_lo, x_hi, y_lo, y_hi (, z_lo, z_hi)]
    wall_vel: np.ndarray     # [2 dim]
    radius: np.ndarray       # (N,)
    x: np.ndarray            # (N, dim)
    v: np.ndarray            # (N, dim)
    w: np.ndarray            # (N,) in 2D, (N, 3) in 3D
    time: float = 0.0
    raw: dict | None = None  # the parsed JSON, to write back unchanged fields

    @property
    def n(self) -> int:
        return len(self.radius)

    @property
    def dim(self) -> int:
        return self.x.shape[1]

    @property
    def mass(self) -> np.ndarray:
        return self.params.get("density", 1.0) * grain_volume(self.radius, self.dim)

    @property
    def inertia(self) -> np.ndarray:
        return (0.5 if self.dim == 2 else 0.4) * self.mass * self.radius ** 2


def grain_volume(radius: np.ndarray, dim: int) -> np.ndarray:
    """Area of a disk (dim 2) or volume of a sphere (dim 3) of these radii."""
    return math.pi * radius ** 2 if dim == 2 else 4.0 / 3.0 * math.pi * radius ** 3


def load_packing(path: str) -> Packing:
    with open(path) as f:
        d = json.load(f)
    dim = d.get("dim", 2)
    if dim not in (2, 3):
        raise SystemExit(f"{path}: dim must be 2 or 3 (dim={dim})")
    rot = 1 if dim == 2 else 3
    g = d["grains"]
    n = len(g["radius"])
    w = np.asarray(g.get("angular_velocity", [0.0] * rot * n), float)
    return Packing(
        params=dict(d["params"]),
        walls=np.asarray(d["walls"]["position"], float),
        wall_vel=np.asarray(d["walls"].get("velocity", [0.0] * 2 * dim), float),
        radius=np.asarray(g["radius"], float),
        x=np.asarray(g["position"], float).reshape(n, dim),
        v=np.asarray(g.get("velocity", [0.0] * dim * n), float).reshape(n, dim),
        w=w if dim == 2 else w.reshape(n, 3),
        time=float(d.get("time", 0.0)),
        raw=d,
    )


def save_packing(p: Packing, path: str) -> None:
    d = dict(p.raw) if p.raw else {}
    d["dim"] = p.dim
    d["time"] = p.time
    d["params"] = p.params
    d["walls"] = {"position": p.walls.tolist(), "velocity": p.wall_vel.tolist()}
    d["grains"] = {
        "radius": p.radius.tolist(),
        "position": p.x.ravel().tolist(),
        "velocity": p.v.ravel().tolist(),
        "angular_velocity": p.w.ravel().tolist(),
    }
    with open(path, "w") as f:
        json.dump(d, f)


def default_params(radius: np.ndarray, density: float = 1.0, dt_factor: float = 0.01,
                   dim: int = 2) -> dict:
    """model.md section 1 defaults for the given radii (disks, or spheres
    with dim = 3)."""
    m = density * grain_volume(radius, dim)
    kn = 1600.0
    gamma = 0.9 * math.sqrt(kn * m.mean())
    return {"kn": kn, "kt": kn, "gamma_n": gamma, "gamma_t": gamma, "mu": 0.25,
            "mu_wall": 0.0, "density": density, "dt": dt_factor * math.sqrt(m.min() / kn),
            "m_wall": 0.01, "f0": 0.8}


def make_test_packing(n: int, seed: int = 1, v_scale: float = 0.05, spacing: float = 1.9) -> Packing:
    """A stand-in for `dem prepare`, for developing the LAMMPS side only.

    Disks with radii uniform in [0.7, 1] r_max on a triangular lattice of
    spacing `spacing` r_max, slightly jittered, inside walls that touch the
    outer rows: neighbours with r_i + r_j > spacing r_max overlap (by up to
    (2 - spacing) r_max), small grains are free, so there are contacts,
    collisions, openings and sliding. Random
    velocities of order v_scale give motion. r_max is chosen so that the
    packing is about 0.8 across (model.md section 2).
    """
    rng = np.random.default_rng(seed)
    cols = max(2, int(round(math.sqrt(n * 2 / math.sqrt(3)))))
    rows = int(math.ceil(n / cols))
    r_max = 0.8 / (2 * cols + 1)
    a = spacing * r_max
    pts = []
    for k in range(rows):
        for i in range(cols):
            pts.append((a * (i + 0.5 * (k % 2)), a * math.sqrt(3) / 2 * k))
    pts = np.array(pts[:n]) + r_max + 0.1
    pts += rng.uniform(-0.002, 0.002, pts.shape) * r_max
    radius = rng.uniform(0.7, 1.0, n) * r_max
    # walls slightly inside the outermost grains' surfaces (small wall overlaps)
    walls = np.array([pts[:, 0].min() - r_max * 0.99, pts[:, 0].max() + r_max * 0.99,
                      pts[:, 1].min() - r_max * 0.99, pts[:, 1].max() + r_max * 0.99])
    params = default_params(radius)
    m = params["density"] * math.pi * radius ** 2
    v = rng.uniform(-v_scale, v_scale, (n, 2))
    v -= (m[:, None] * v).sum(0) / m.sum()
    w = rng.uniform(-v_scale, v_scale, n) / r_max
    return Packing(params=params, walls=walls, wall_vel=np.zeros(4), radius=radius,
                   x=pts, v=v, w=w, raw={"dim": 2})


def make_test_packing_3d(n: int, seed: int = 1, v_scale: float = 0.05,
                         spacing: float = 1.77) -> Packing:
    """3D stand-in for `dem prepare --dim 3` (for the cross-check's
    --self-test): spheres with radii uniform in [0.7, 1] r_max on an fcc
    lattice of nearest-neighbour distance `spacing` r_max, slightly
    jittered, inside six walls that touch the outer layers; neighbours with
    r_i + r_j > spacing r_max overlap. The first n sites of the smallest cube
    of fcc cells that holds them, r_max so that it is about 0.8 across."""
    rng = np.random.default_rng(seed)
    k = max(1, int(math.ceil((n / 4) ** (1 / 3))))
    cube = spacing * math.sqrt(2)            # fcc cube edge in r_max
    r_max = 0.8 / (k * cube + 2)
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    cells = np.array(list(itertools.product(range(k), repeat=3)), float)
    pts = (cells[:, None, :] + basis[None]).reshape(-1, 3)
    pts = pts[np.lexsort((pts[:, 0], pts[:, 1], pts[:, 2]))][:n]   # layer by layer in z
    pts = pts * cube * r_max + r_max + 0.1
    pts += rng.uniform(-0.002, 0.002, pts.shape) * r_max
    radius = rng.uniform(0.7, 1.0, n) * r_max
    walls = np.array([f(pts[:, a]) + s * r_max * 0.99 for a in range(3)
                      for f, s in ((np.min, -1), (np.max, 1))])
    params = default_params(radius, dim=3)
    m = params["density"] * grain_volume(radius, 3)
    v = rng.uniform(-v_scale, v_scale, (n, 3))
    v -= (m[:, None] * v).sum(0) / m.sum()
    w = rng.uniform(-v_scale, v_scale, (n, 3)) / r_max
    return Packing(params=params, walls=walls, wall_vel=np.zeros(6), radius=radius,
                   x=pts, v=v, w=w, raw={"dim": 3})


def mean_effective_mass(p: Packing) -> float:
    """Mean of m_i m_j / (m_i + m_j) over the packing's touching pairs
    (falls back to m_mean/2 when there are no contacts)."""
    i, j, _ = contacts_from_geometry(p.x, p.radius)
    m = p.mass
    if len(i) == 0:
        return 0.5 * m.mean()
    return float(np.mean(m[i] * m[j] / (m[i] + m[j])))


def contacts_from_geometry(x: np.ndarray, radius: np.ndarray, skin: float = 0.0):
    """All pairs i<j with |x_i - x_j| < r_i + r_j + skin, via a cell grid
    (O(N)), in 2D or 3D (x of shape (N, dim)); returns (i, j, dist)."""
    n, dim = x.shape
    cell = 2 * radius.max() + skin
    c = np.floor((x - x.min(0)) / cell).astype(np.int64) + 1
    stride = np.cumprod(np.concatenate([[1], c.max(0)[:-1] + 3]))
    key = c @ stride
    order = np.argsort(key, kind="stable")
    skey = key[order]
    I, J = [], []
    for off in itertools.product((-1, 0, 1), repeat=dim):
        nk = key + np.dot(off, stride)
        lo = np.searchsorted(skey, nk, "left")
        hi = np.searchsorted(skey, nk, "right")
        cnt = hi - lo
        ii = np.repeat(np.arange(n), cnt)
        starts = np.repeat(lo, cnt)
        offs = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        jj = order[starts + offs]
        keep = ii < jj
        I.append(ii[keep]); J.append(jj[keep])
    i = np.concatenate(I); j = np.concatenate(J)
    d = np.linalg.norm(x[i] - x[j], axis=1)
    keep = d < radius[i] + radius[j] + skin
    i, j, d = i[keep], j[keep], d[keep]
    o = np.lexsort((j, i))
    return i[o], j[o], d[o]


# ---------------------------------------------------------------------------
# LAMMPS data file and runs
# ---------------------------------------------------------------------------

def write_data_file(p: Packing, path: str, margin: float | None = None) -> None:
    """LAMMPS data file, atom_style sphere: 2D disks (z = 0, box -0.5..0.5 in
    z) or 3D spheres.

    The box is non-periodic ('f f p' in 2D, 'f f f' in 3D) and encloses the
    walls with a margin of one r_max: the grains are kept in by fix wall/gran,
    the box only has to contain them. In 2D the densities written here are
    placeholders: the input scripts call `set ... density/disc rho` so that
    LAMMPS uses the disk mass rho*pi*r^2 (read_data gives the sphere mass
    4/3 pi r^3 rho, which is right in 3D). Angular velocities are about z in
    2D, vectors in 3D; %.17g keeps doubles exact.
    """
    if margin is None:
        margin = p.radius.max()
    dim = p.dim
    rmax = p.radius.max()
    names = "xyz"
    rho = p.params.get("density", 1.0)
    with open(path, "w") as f:
        f.write(f"LAMMPS data file from scripts/lammps/lammpsio.py ({'2D disks' if dim == 2 else '3D spheres'})\n\n")
        f.write(f"{p.n} atoms\n1 atom types\n\n")
        for a in range(dim):
            lo = min(p.walls[2 * a], p.x[:, a].min() - rmax) - margin
            hi = max(p.walls[2 * a + 1], p.x[:, a].max() + rmax) + margin
            f.write(f"{lo:.17g} {hi:.17g} {names[a]}lo {names[a]}hi\n")
        if dim == 2:
            f.write("-0.5 0.5 zlo zhi\n")
        f.write("\nAtoms # sphere\n\n")
        z = p.x[:, 2] if dim == 3 else np.zeros(p.n)
        for k in range(p.n):
            f.write(f"{k + 1} 1 {2 * p.radius[k]:.17g} {rho:.17g} "
                    f"{p.x[k, 0]:.17g} {p.x[k, 1]:.17g} {z[k]:.17g}\n")
        f.write("\nVelocities\n\n")
        vz = p.v[:, 2] if dim == 3 else np.zeros(p.n)
        w = p.w if dim == 3 else np.stack([np.zeros(p.n), np.zeros(p.n), p.w], 1)
        for k in range(p.n):
            f.write(f"{k + 1} {p.v[k, 0]:.17g} {p.v[k, 1]:.17g} {vz[k]:.17g} "
                    f"{w[k, 0]:.17g} {w[k, 1]:.17g} {w[k, 2]:.17g}\n")


def lammps_binary() -> str:
    """Path of the LAMMPS executable; installs Debian's `lammps` if missing."""
    out = subprocess.run(["bash", os.path.join(HERE, "ensure_lammps.sh")],
                         check=True, capture_output=True, text=True)
    return out.stdout.strip().splitlines()[-1]


def mpirun_command() -> list[str] | None:
    """`mpirun` prefix for 2 ranks if Open MPI / MPICH is installed and LAMMPS
    is linked against it, else None."""
    exe = shutil.which("mpirun") or shutil.which("mpiexec")
    if not exe:
        return None
    # a serial (non-MPI) LAMMPS build cannot use several ranks
    ldd = subprocess.run(["ldd", lammps_binary()], capture_output=True, text=True).stdout
    if "libmpi" not in ldd:
        return None
    cmd = [exe]
    ver = subprocess.run([exe, "--version"], capture_output=True, text=True)
    if "Open MPI" in ver.stdout + ver.stderr:
        # root is refused by Open MPI unless explicitly allowed; no core
        # binding and yield when idle: on a shared 2-core machine a busy-polling
        # rank that loses its core to another job stalls the other rank
        cmd += ["--allow-run-as-root", "--bind-to", "none", "--mca", "mpi_yield_when_idle", "1"]
    return cmd


def run_lammps(input_file: str, variables: dict, workdir: str, log: str = "log.lammps",
               nprocs: int = 1, quiet: bool = True) -> str:
    """Run LAMMPS on `input_file` with `-var name value` for each variable;
    returns the log file's path. Raises with the log tail on failure."""
    lmp = lammps_binary()
    cmd = [lmp, "-in", os.path.abspath(input_file), "-log", log, "-nocite"]
    if quiet:
        cmd += ["-screen", "none"]
    for k, v in variables.items():
        cmd += ["-var", k, (f"{v:.17g}" if isinstance(v, float) else str(v))]
    if nprocs > 1:
        pre = mpirun_command()
        if pre is None:
            raise RuntimeError("no MPI build of LAMMPS available")
        cmd = pre + ["-np", str(nprocs)] + cmd
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
               OMP_NUM_THREADS="1")
    r = subprocess.run(cmd, cwd=workdir, capture_output=True, text=True, env=env)
    logpath = os.path.join(workdir, log)
    if r.returncode != 0:
        tail = ""
        if os.path.exists(logpath):
            with open(logpath) as f:
                tail = "".join(f.readlines()[-30:])
        raise RuntimeError(f"LAMMPS failed ({r.returncode}): {' '.join(cmd)}\n{tail}\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}")
    return logpath


LOOP_RE = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")


def parse_loop_times(logpath: str) -> list[tuple[float, int, int, int]]:
    """All 'Loop time of X on P procs for K steps with N atoms' lines of a log:
    [(seconds, procs, steps, atoms), ...]."""
    with open(logpath) as f:
        return [(float(a), int(b), int(c), int(d)) for a, b, c, d in LOOP_RE.findall(f.read())]


def parse_thermo(logpath: str) -> list[dict[str, float]]:
    """The thermo rows of the last run of a log, as {column: value}: the
    block between the header line that starts with "Step" and "Loop time"."""
    with open(logpath) as f:
        lines = f.read().splitlines()
    rows: list[dict[str, float]] = []
    names = None
    for ln in lines:
        words = ln.split()
        if words and words[0] == "Step":
            names, rows = words, []
        elif ln.startswith("Loop time"):
            names = None
        elif names and len(words) == len(names):
            try:
                rows.append(dict(zip(names, map(float, words))))
            except ValueError:
                pass
    return rows


# ---------------------------------------------------------------------------
# Dumps
# ---------------------------------------------------------------------------

def read_dump(path: str) -> list[tuple[int, dict[str, np.ndarray]]]:
    """Parse a LAMMPS text dump (custom or local): list of (timestep, columns)
    with each column a float array (rows as in the file)."""
    frames = []
    with open(path) as f:
        lines = f.read().splitlines()
    k = 0
    while k < len(lines):
        if not lines[k].startswith("ITEM: TIMESTEP"):
            k += 1
            continue
        step = int(lines[k + 1]); k += 2
        assert lines[k].startswith("ITEM: NUMBER OF"), lines[k]
        count = int(lines[k + 1]); k += 2
        assert lines[k].startswith("ITEM: BOX BOUNDS"); k += 4
        assert lines[k].startswith("ITEM: ATOMS") or lines[k].startswith("ITEM: ENTRIES"), lines[k]
        names = lines[k].split()[2:]; k += 1
        if count:
            data = np.array([ln.split() for ln in lines[k:k + count]], dtype=float)
        else:
            data = np.zeros((0, len(names)))
        k += count
        frames.append((step, {nm: data[:, c] for c, nm in enumerate(names)}))
    return frames


# ---------------------------------------------------------------------------
# Cross-check runs
# ---------------------------------------------------------------------------

def lammps_crosscheck_run(p: Packing, steps: int, every: int, workdir: str,
                          skin_factor: float = 0.3) -> list[dict]:
    """Run in.crosscheck.lmp from packing `p` (fixed walls at p.walls, 2D or
    3D) and return the records in the engine's trajectory layout:
    [{"step", "position" (N,dim), "velocity" (N,dim), "angular_velocity"
      (N,) in 2D, (N,3) in 3D, "contacts": {"i", "j", "normal_force",
      "tangential_force"}}, ...]
    with 0-based indices, i < j, touching pairs only; the tangential force on
    i is its component along t = (-n_y, n_x) in 2D, the vector (K,3) in 3D."""
    dim = p.dim
    os.makedirs(workdir, exist_ok=True)
    write_data_file(p, os.path.join(workdir, "packing.data"))
    pr = p.params
    names = "xyz"[:dim]
    variables = dict(data="packing.data", dim=dim, rho=float(pr.get("density", 1.0)),
                     skin=float(skin_factor * p.radius.max()),
                     kn=float(pr["kn"]), kt=float(pr["kt"]), gn=float(pr["gamma_n"]),
                     xgt=float(pr["gamma_t"] / pr["gamma_n"]), mu=float(pr["mu"]),
                     dt=float(pr["dt"]), steps=steps, every=every, prefix="")
    for a, c in enumerate(names):
        variables[f"{c}lo"] = float(p.walls[2 * a])
        variables[f"{c}hi"] = float(p.walls[2 * a + 1])
    run_lammps(os.path.join(HERE, "in.crosscheck.lmp"), variables, workdir)
    atoms = read_dump(os.path.join(workdir, "atoms.dump"))
    contacts = dict(read_dump(os.path.join(workdir, "contacts.dump")))
    records = []
    for step, a in atoms:
        ids = a["id"].astype(int) - 1
        assert np.array_equal(ids, np.arange(p.n)), "atom dump not sorted / atoms lost"
        rec = {"step": step, "time": step * pr["dt"],
               "position": np.stack([a[c] for c in names], 1),
               "velocity": np.stack([a["v" + c] for c in names], 1),
               "angular_velocity": (a["omegaz"].copy() if dim == 2 else
                                    np.stack([a["omega" + c] for c in "xyz"], 1)),
               "mass": a["mass"].copy()}
        c = contacts.get(step)
        if c is None or len(c.get("c_pid[1]", [])) == 0:
            rec["contacts"] = {"i": np.zeros(0, int), "j": np.zeros(0, int),
                               "normal_force": np.zeros(0),
                               "tangential_force": np.zeros(0) if dim == 2 else np.zeros((0, 3))}
        else:
            i = c["c_pid[1]"].astype(int) - 1
            j = c["c_pid[2]"].astype(int) - 1
            dist, fn = c["c_pf[1]"], c["c_pf[2]"]
            fs = np.stack([c[f"c_pf[{3 + k}]"] for k in range(dim)], 1)
            dx = np.stack([c[f"c_pf[{3 + dim + k}]"] for k in range(dim)], 1)   # x_i - x_j
            # sanity: the two computes list the same pairs in the same order
            dpos = rec["position"][i] - rec["position"][j]
            assert np.allclose(dpos, dx, rtol=0, atol=1e-9), "property/local and pair/local disagree"
            touch = dist < p.radius[i] + p.radius[j]
            i, j, fn, fs, dx, dist = i[touch], j[touch], fn[touch], fs[touch], dx[touch], dist[touch]
            if dim == 2:
                # tangential force on i along t = (-n_y, n_x), n = (x_i - x_j)/|.|
                n = dx / dist[:, None]
                ft = -n[:, 1] * fs[:, 0] + n[:, 0] * fs[:, 1]
            else:
                ft = fs
            # order as i < j. 2D: the swap turns n and t round and the force on
            # j is minus the force on i, so the signed component along the new
            # t is unchanged; 3D: the vector on j is minus the one on i.
            sw = i > j
            i[sw], j[sw] = j[sw], i[sw].copy()
            if dim == 3:
                ft = np.where(sw[:, None], -ft, ft)
            o = np.lexsort((j, i))
            rec["contacts"] = {"i": i[o], "j": j[o], "normal_force": fn[o], "tangential_force": ft[o]}
        records.append(rec)
    return records
