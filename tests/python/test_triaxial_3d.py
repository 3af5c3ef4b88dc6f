"""The simulator in 3D (`dim:=3`, spheres, six walls) driven by the loader,
seen from rclpy: RunDescription, Walls, Observables, ParticleStates and
Contacts decode with three components per vector and six walls, and the
state is physical: after the preparation every wall is pushed by the
grains, every grain centre is inside the box, contact normals are unit
vectors with the tangential forces in the contact plane, and the loader
raises the force on the z walls only (model.md 3, 6).

Small run: N = 16 spheres, preparation from t = -5 (a few seconds).
"""

import math
import os
import time

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from granular_msgs.msg import Contacts, Observables, ParticleStates, RunDescription, Walls

RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
BEST_EFFORT = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
N = 16
WALLS = ["x_lo", "x_hi", "y_lo", "y_hi", "z_lo", "z_hi"]
F0 = 0.8


def by_step(msgs):
    """One message per step (a simulator may publish a state more than once)."""
    return {m.step: m for m in msgs}


def test_triaxial_topics_decode_in_3d(ros, processes, binaries):
    probe = ros.node("probe3d")
    got = {"run": [], "walls": [], "obs": [], "particles": [], "contacts": []}
    probe.create_subscription(RunDescription, "/run", got["run"].append, LATCHED)
    probe.create_subscription(Walls, "/walls", got["walls"].append, RELIABLE)
    probe.create_subscription(Observables, "/observables", got["obs"].append, RELIABLE)
    probe.create_subscription(ParticleStates, "/particles", got["particles"].append, BEST_EFFORT)
    probe.create_subscription(Contacts, "/contacts", got["contacts"].append, BEST_EFFORT)
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros.domain))
    sim = processes.start([
        binaries["simulator"], "--ros-args", "-p", "dim:=3", "-p", f"n:={N}", "-p", "seed:=3",
        "-p", "preparation.t_start:=-5.0", "-p", "t_end:=2.0", "-p", "snapshot_period:=0.5",
        "-p", "snapshot_max_rate_hz:=0.0", "-p", "preparation_report_period:=0.0",
    ], env)
    processes.start([binaries["loader"], "--ros-args", "-p", "alpha:=0.2"], env)
    ros.spin_until(lambda: sim.popen.poll() is not None, 50, "the 3D simulator to reach t_end")
    assert sim.popen.returncode == 0, "".join(sim.stderr_tail)
    deadline = time.monotonic() + 1.0
    while time.monotonic() < deadline:
        ros.executor.spin_once(timeout_sec=0.02)

    # RunDescription.
    assert got["run"], "no RunDescription"
    run = got["run"][-1]
    assert (run.dim, run.n, run.boundary) == (3, N, "walls")
    assert "dim: 3" in run.config_yaml

    # Walls: six of them, three lengths and stresses.
    walls = by_step(w for w in got["walls"] if w.time >= 0)
    assert walls, "no Walls during the loading"
    for w in walls.values():
        assert w.dim == 3 and list(w.name) == WALLS
        assert all(len(a) == 6 for a in (w.position, w.velocity, w.applied_force, w.contact_force))
        assert len(w.length) == 3 and len(w.stress) == 3
        for a in range(3):
            assert math.isclose(w.length[a], w.position[2 * a + 1] - w.position[2 * a], rel_tol=1e-12)
        # sigma_z = f_z / (L_x L_y) (Walls.msg), from the applied forces.
        f_z = 0.5 * (w.applied_force[4] + w.applied_force[5])
        assert math.isclose(w.stress[2], f_z / (w.length[0] * w.length[1]), rel_tol=1e-9)
    first = walls[min(walls)]
    # Prepared: the grains push on every one of the six walls.
    assert all(f > 0 for f in first.contact_force), list(first.contact_force)
    last = walls[max(walls)]
    assert last.time >= 1.9
    # The loader raises the z walls only; the side walls stay at f0.
    assert all(math.isclose(f, F0, rel_tol=1e-12) for f in last.applied_force[:4])
    assert all(f > F0 + 0.1 for f in last.applied_force[4:]), list(last.applied_force)

    # Observables: f/f0 is the z walls' force over f0.
    obs = by_step(o for o in got["obs"] if o.time >= 0)
    common = sorted(set(obs) & set(walls))
    assert common, "no Observables and Walls of the same step"
    for s in common:
        f_z = 0.5 * (walls[s].applied_force[4] + walls[s].applied_force[5])
        assert math.isclose(obs[s].f_over_f0, f_z / F0, rel_tol=1e-9)
    assert 0.0 < obs[common[-1]].packing_fraction < 0.75  # random packings of spheres: < 0.64 + margin

    # ParticleStates: 3 components per position, velocity and angular velocity.
    particles = by_step(p for p in got["particles"] if p.time >= 0)
    assert particles, "no ParticleStates during the loading"
    for p in particles.values():
        assert (p.dim, p.n) == (3, N)
        assert len(p.radius) == N and len(p.kinetic_energy) == N
        assert len(p.position) == len(p.velocity) == len(p.angular_velocity) == 3 * N
        w = walls.get(p.step)
        if w is None:
            continue
        for k in range(N):
            for a in range(3):
                x = p.position[3 * k + a]
                assert w.position[2 * a] < x < w.position[2 * a + 1], (k, a, x)

    # Contacts: unit normals, tangential forces in the contact plane, wall
    # contacts with the wall's inward normal and no tangential force.
    contacts = by_step(c for c in got["contacts"] if c.time >= 0)
    assert contacts, "no Contacts during the loading"
    walls_touched = set()
    for c in contacts.values():
        k = len(c.i)
        assert c.dim == 3 and k > 0
        assert len(c.normal) == len(c.tangential_force) == 3 * k
        assert len(c.j) == len(c.is_wall) == len(c.status) == len(c.normal_force) == len(c.overlap) == k
        for q in range(k):
            n = c.normal[3 * q:3 * q + 3]
            ft = c.tangential_force[3 * q:3 * q + 3]
            assert math.isclose(math.hypot(*n), 1.0, rel_tol=1e-9)
            assert c.normal_force[q] >= 0.0
            if c.is_wall[q]:
                j = c.j[q]
                assert j < 6 and c.status[q] == Contacts.SLIDING
                axis, inward = j // 2, (1.0 if j % 2 == 0 else -1.0)
                assert [n[a] for a in range(3)] == [inward if a == axis else 0.0 for a in range(3)]
                assert list(ft) == [0.0, 0.0, 0.0]
                walls_touched.add(j)
            else:
                assert c.i[q] < c.j[q] < N
                dot = sum(a * b for a, b in zip(n, ft))
                assert abs(dot) <= 1e-9 * max(1.0, math.hypot(*ft)), (q, dot)
                # Coulomb: |F_t| <= mu F_n (mu = 0.25 from t = 0 on), within rounding.
                assert math.hypot(*ft) <= 0.25 * c.normal_force[q] * (1 + 1e-6) + 1e-12
    assert walls_touched == set(range(6))
