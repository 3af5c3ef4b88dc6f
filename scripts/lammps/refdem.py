"""A small numpy reference implementation of the contact law (model.md 2),
2D disks or 3D spheres, used to check that the LAMMPS input really implements
the law we think (and, with `overlap_factor=True`, what the engine should
compute), so that an engine/LAMMPS difference can be attributed.

Law, per touching pair i<j (delta = r_i + r_j - |x_i - x_j| > 0 is the overlap,
D_n = -delta; n from j to i; 2D: t = (-n_y, n_x)):
  v_n   = (v_i - v_j).n
  v_t   = c (v_i - v_j).t - r_i w_i - r_j w_j                       (2D)
  v_t   = c (v_i - v_j)_t - (r_i w_i + r_j w_j) x n                 (3D, a vector)
          c = 1 - delta/(r_i + r_j) with the model.md [2.4] factor, c = 1 as in LAMMPS
  F_n   = max(0, kn delta - gamma_n v_n)                 (never attractive)
  3D: the spring is first turned into the current tangent plane (see
      `tangent_frame`), then
  xi   += v_t dt   (tangential spring, created at 0 when the contact forms)
  F_t   = -kt xi - gamma_t v_t; if |F_t| > mu F_n: F_t = mu F_n F_t/|F_t| and
          xi = -(F_t + gamma_t v_t)/kt                  (spring shortened)
  force on i: F_n n + F_t (2D: F_t t), on j the opposite;
  torque on i and on j: -l F_t (2D), -l n x F_t (3D), lever arm l = r (or r - delta/2)
Walls (frictionless): F = max(0, kn (r - d) - gamma_n v_n) along the inward normal.
Integrator: velocity Verlet as LAMMPS fix nve/sphere (half kick, drift, forces
with half-step velocities, half kick). The initial force evaluation does not
advance the springs (as LAMMPS's setup). The spring update order (turn,
advance, then force) is LAMMPS's and the engine's.

3D tangent frame (`tangent_frame`), before xi += v_t dt:
  "lammps"  pair granular (linear_history): with s = xi.n, if |s| kt > 1e-10
            mu F_n: xi -= s n, then xi *= |xi_old|/|xi| (0 if |xi| = 0);
            otherwise xi is left as it is (its normal part stays in F_t);
  "engine"  granular-dem (math.rs tangent_rotate): the same projection and
            rescaling whenever xi != 0 (no threshold);
  "project" projection without the rescaling, and "none" no turning at all:
            not either code's rule; to measure what a different rule would do.
"""

from __future__ import annotations

import numpy as np


class RefDEM:
    def __init__(self, packing, overlap_factor=False, lever="radius", skin_factor=0.3,
                 lammps_setup_quirk=True, advance_springs_at_setup=False,
                 restore_springs_at_setup=False, tangent_frame="lammps"):
        p = packing
        self.dim = p.dim
        if tangent_frame not in ("lammps", "engine", "project", "none"):
            raise ValueError(f"tangent_frame {tangent_frame!r}")
        self.tangent_frame = tangent_frame
        self.kn = p.params["kn"]; self.kt = p.params["kt"]
        self.gn = p.params["gamma_n"]; self.gt = p.params["gamma_t"]
        self.mu = p.params["mu"]; self.dt = p.params["dt"]
        self.r = p.radius.copy(); self.m = p.mass; self.I = p.inertia
        self.I_rot = self.I if self.dim == 2 else self.I[:, None]   # broadcasts over w
        self.x = p.x.copy(); self.v = p.v.copy(); self.w = p.w.copy()
        self.walls = p.walls.copy()
        self.overlap_factor = overlap_factor
        self.lever = lever
        self.lammps_setup_quirk = lammps_setup_quirk
        # granular-dem's first version advanced the springs by v_t dt in its
        # initial force evaluation too; LAMMPS does not.
        self.advance_springs_at_setup = advance_springs_at_setup
        self.skin = skin_factor * self.r.max()
        self.springs: dict[tuple[int, int], float | np.ndarray] = {}
        self.step = 0
        self._build()
        springs0 = self.xi.copy()
        self.f, self.tq = self._forces(update=False)
        if restore_springs_at_setup:
            # granular-dem (Simulation::evaluate_forces): the initial
            # evaluation reports capped forces but leaves the springs as they
            # were (zero): no time has passed
            self.xi = springs0

    # candidate pairs (Verlet list)
    def _build(self):
        from lammpsio import contacts_from_geometry
        i, j, _ = contacts_from_geometry(self.x, self.r, self.skin)
        self.pi, self.pj = i, j
        if self.dim == 2:
            self.xi = np.array([self.springs.get((a, b), 0.0) for a, b in zip(i.tolist(), j.tolist())])
        else:
            zero = np.zeros(3)
            self.xi = np.array([self.springs.get((a, b), zero) for a, b in zip(i.tolist(), j.tolist())],
                               float).reshape(len(i), 3)
        self.x_build = self.x.copy()

    def _pair_kinematics(self, v, w):
        i, j = self.pi, self.pj
        d = self.x[i] - self.x[j]
        dist = np.linalg.norm(d, axis=1)
        n = d / dist[:, None]
        delta = self.r[i] + self.r[j] - dist
        vr = v[i] - v[j]
        vn = (vr * n).sum(1)
        c = 1.0 - delta / (self.r[i] + self.r[j]) if self.overlap_factor else 1.0
        if self.dim == 2:
            t = np.stack([-n[:, 1], n[:, 0]], 1)
            vt = c * (vr * t).sum(1) - self.r[i] * w[i] - self.r[j] * w[j]
        else:
            t = None
            wr = self.r[i][:, None] * w[i] + self.r[j][:, None] * w[j]
            c = c[:, None] if self.overlap_factor else c
            vt = c * (vr - n * vn[:, None]) - np.cross(wr, n)
        return n, t, delta, vn, vt

    def _forces(self, update=True, v=None, w=None):
        if self.dim == 3:
            return self._forces_3d(update, v, w)
        v = self.v if v is None else v
        w = self.w if w is None else w
        i, j = self.pi, self.pj
        n, t, delta, vn, vt = self._pair_kinematics(v, w)
        touch = delta > 0
        self.xi[~touch] = 0.0                        # open: spring forgotten
        fn = np.where(touch, np.maximum(0.0, self.kn * delta - self.gn * vn), 0.0)
        if update or self.advance_springs_at_setup:
            self.xi[touch] += vt[touch] * self.dt
        ft = -self.kt * self.xi - self.gt * vt
        cap = self.mu * fn
        slide = touch & (np.abs(ft) > cap)
        ft_c = np.where(slide, cap * np.sign(ft), ft)
        if not update and self.lammps_setup_quirk:
            # LAMMPS (pair granular, 29Sep2021): when the trial force exceeds
            # the cap and the spring is exactly zero -- which only happens in
            # the setup evaluation, where springs are not advanced -- the
            # tangential force is set to 0 instead of mu F_n.
            # (and the spring stays at zero)
            zero = slide & (self.xi == 0.0)
            ft_c = np.where(zero, 0.0, ft_c)
            slide = slide & ~zero
        self.xi = np.where(slide, -(ft_c + self.gt * vt) / self.kt, self.xi)
        ft = np.where(touch, ft_c, 0.0)
        self.last = dict(i=i[touch], j=j[touch], fn=fn[touch], ft=ft[touch])
        F = n * fn[:, None] + t * ft[:, None]
        f = np.zeros_like(self.x)
        np.add.at(f, i, F); np.add.at(f, j, -F)
        if self.lever == "radius":
            li, lj = self.r[i], self.r[j]
        else:
            li, lj = self.r[i] - 0.5 * delta, self.r[j] - 0.5 * delta
        tq = np.zeros(len(self.r))
        np.add.at(tq, i, -li * ft); np.add.at(tq, j, -lj * ft)
        self._walls(f, v)
        return f, tq

    def _turn_springs(self, touch, n, fn):
        """3D: turn the springs of the touching pairs into the current
        tangent plane (`tangent_frame`, see the module docstring)."""
        if self.tangent_frame == "none":
            return
        xi = self.xi
        rsht = (xi * n).sum(1)
        if self.tangent_frame == "lammps":
            turn = touch & (np.abs(rsht) * self.kt > 1e-10 * (self.mu * fn))
        else:
            turn = touch & np.any(xi != 0.0, axis=1)
        shrmag = np.linalg.norm(xi, axis=1)
        prj = xi - rsht[:, None] * n
        if self.tangent_frame == "project":
            self.xi = np.where(turn[:, None], prj, xi)
            return
        prjmag = np.linalg.norm(prj, axis=1)
        scale = np.where(prjmag > 0, shrmag / np.where(prjmag > 0, prjmag, 1.0), 0.0)
        self.xi = np.where(turn[:, None], prj * scale[:, None], xi)

    def _walls(self, f, v):
        """Frictionless walls: x_lo, x_hi, y_lo, y_hi (, z_lo, z_hi), inward normals."""
        for k in range(2 * self.dim):
            axis, sgn = k // 2, (1 if k % 2 == 0 else -1)
            dist = sgn * (self.x[:, axis] - self.walls[k])
            ov = self.r - dist
            vnw = sgn * v[:, axis]
            fw = np.where(ov > 0, np.maximum(0.0, self.kn * ov - self.gn * vnw), 0.0)
            f[:, axis] += sgn * fw

    def _forces_3d(self, update=True, v=None, w=None):
        v = self.v if v is None else v
        w = self.w if w is None else w
        i, j = self.pi, self.pj
        n, _, delta, vn, vt = self._pair_kinematics(v, w)
        touch = delta > 0
        self.xi[~touch] = 0.0                        # open: spring forgotten
        fn = np.where(touch, np.maximum(0.0, self.kn * delta - self.gn * vn), 0.0)
        if update or self.advance_springs_at_setup:
            self._turn_springs(touch, n, fn)
            self.xi[touch] += vt[touch] * self.dt
        ft = -self.kt * self.xi - self.gt * vt
        fs = np.linalg.norm(ft, axis=1)
        cap = self.mu * fn
        slide = touch & (fs > cap)
        ft_c = np.where(slide[:, None], ft * (cap / np.where(slide, fs, 1.0))[:, None], ft)
        if not update and self.lammps_setup_quirk:
            # LAMMPS: over the cap with a zero spring (setup only): F_t = 0
            zero = slide & np.all(self.xi == 0.0, axis=1)
            ft_c = np.where(zero[:, None], 0.0, ft_c)
            slide = slide & ~zero
        self.xi = np.where(slide[:, None], -(ft_c + self.gt * vt) / self.kt, self.xi)
        ft = np.where(touch[:, None], ft_c, 0.0)
        self.last = dict(i=i[touch], j=j[touch], fn=fn[touch], ft=ft[touch])
        F = n * fn[:, None] + ft
        f = np.zeros_like(self.x)
        np.add.at(f, i, F); np.add.at(f, j, -F)
        if self.lever == "radius":
            li, lj = self.r[i], self.r[j]
        else:
            li, lj = self.r[i] - 0.5 * delta, self.r[j] - 0.5 * delta
        m = np.cross(n, ft)
        tq = np.zeros((len(self.r), 3))
        np.add.at(tq, i, -li[:, None] * m); np.add.at(tq, j, -lj[:, None] * m)
        self._walls(f, v)
        return f, tq

    def contact_forces_at_full_step(self):
        """The forces LAMMPS's compute pair/local reports: the stored springs
        with the current (full-step) velocities, capped, springs untouched."""
        n, t, delta, vn, vt = self._pair_kinematics(self.v, self.w)
        touch = delta > 0
        fn = np.maximum(0.0, self.kn * delta - self.gn * vn)
        ft = -self.kt * self.xi - self.gt * vt
        cap = self.mu * fn
        over = np.abs(ft) > cap
        ft = np.where(over, cap * np.sign(ft), ft)
        if self.lammps_setup_quirk:
            ft = np.where(over & (self.xi == 0.0), 0.0, ft)   # single()'s zero-spring branch
        return dict(i=self.pi[touch], j=self.pj[touch], fn=fn[touch], ft=ft[touch])

    def run(self, steps):
        dt = self.dt
        for _ in range(steps):
            self.v += 0.5 * dt * self.f / self.m[:, None]
            self.w += 0.5 * dt * self.tq / self.I_rot
            self.x += dt * self.v
            if np.abs(self.x - self.x_build).max() > 0.5 * self.skin / np.sqrt(self.dim):
                if self.dim == 2:
                    self.springs = {(a, b): s for a, b, s in zip(self.pi.tolist(), self.pj.tolist(), self.xi.tolist()) if s != 0.0}
                else:
                    self.springs = {(a, b): s.copy() for a, b, s in zip(self.pi.tolist(), self.pj.tolist(), self.xi)
                                    if np.any(s != 0.0)}
                self._build()
            self.f, self.tq = self._forces(update=True)
            self.v += 0.5 * dt * self.f / self.m[:, None]
            self.w += 0.5 * dt * self.tq / self.I_rot
            self.step += 1

    def kinetic_energy(self):
        w2 = self.w ** 2 if self.dim == 2 else (self.w ** 2).sum(1)
        return 0.5 * (self.m * (self.v ** 2).sum(1)).sum() + 0.5 * (self.I * w2).sum()


def relaxed_test_packing(n, seed=1, spacing=1.77, rounds=40, steps=500, dim=2):
    """A dense stand-in for `dem prepare` (for --self-test only): the lattice
    packing of lammpsio.make_test_packing (dim 3: make_test_packing_3d, fcc),
    slightly over-compressed (2D: packing fraction ~0.83), relaxed
    frictionless between fixed walls by repeatedly running and zeroing all
    velocities (a crude quench). Gives a jammed packing with overlaps
    delta/(r_i+r_j) ~ 1e-3 (2D: coordination ~3)."""
    import lammpsio as L
    if dim == 2:
        p = L.make_test_packing(n, seed=seed, v_scale=0.0, spacing=spacing)
    else:
        p = L.make_test_packing_3d(n, seed=seed, v_scale=0.0, spacing=spacing)
    mu = p.params["mu"]
    p.params["mu"] = 0.0
    R = RefDEM(p)
    for _ in range(rounds):
        R.run(steps)
        R.v[:] = 0.0
        R.w[:] = 0.0
    p.x = R.x.copy()
    p.v[:] = 0.0
    p.w[:] = 0.0
    p.params["mu"] = mu
    return p
