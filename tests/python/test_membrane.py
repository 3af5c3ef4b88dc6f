"""The simulator with membranes (`boundary:=membrane`, model.md 3) driven by
the loader, seen from rclpy: RunDescription names the boundary; Walls and
Observables decode; the side walls carry no contact force and their
"applied" force is the membranes' inward force, which lies within
(0, 2 k_mem] (the telescoping sum k_mem (n_end - n_start)); the loaded y
walls follow the loader; every grain stays between the membranes' extent
and inside the rigid top and bottom walls; Walls names the membranes'
taut grains (bottom to top, the outermost grain among them up to a skin), their ends' x
and k_mem, which the analyzer's stiffness matrix takes. A membrane in 3D is refused
with exit status 2 naming the key.

Small run: N = 64 disks, preparation from t = -3, settling 1 T.
"""

import os
import subprocess
import time

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from granular_msgs.msg import Contacts, Observables, ParticleStates, RunDescription, Walls

RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
BEST_EFFORT = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
K_MEM = 0.67


def test_membrane_topics_decode(ros, processes, binaries):
    probe = ros.node("probe_membrane")
    got = {"run": [], "walls": [], "obs": [], "particles": [], "contacts": []}
    probe.create_subscription(RunDescription, "/run", got["run"].append, LATCHED)
    probe.create_subscription(Walls, "/walls", got["walls"].append, RELIABLE)
    probe.create_subscription(Observables, "/observables", got["obs"].append, RELIABLE)
    probe.create_subscription(ParticleStates, "/particles", got["particles"].append, BEST_EFFORT)
    probe.create_subscription(Contacts, "/contacts", got["contacts"].append, BEST_EFFORT)
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros.domain))
    sim = processes.start([
        binaries["simulator"], "--ros-args", "-p", "n:=64", "-p", "seed:=2",
        "-p", "preparation.t_start:=-3.0", "-p", "boundary:=membrane", "-p", f"k_mem:={K_MEM}",
        "-p", "settle:=1.0", "-p", "t_end:=3.0", "-p", "snapshot_period:=1.0",
        "-p", "snapshot_max_rate_hz:=0.0", "-p", "preparation_report_period:=0.0",
    ], env)
    processes.start([binaries["loader"], "--ros-args", "-p", "alpha:=0.05"], env)
    ros.spin_until(lambda: sim.popen.poll() is not None, 60, "the membrane run to reach t_end")
    assert sim.popen.returncode == 0, "".join(sim.stderr_tail)
    deadline = time.monotonic() + 1.0
    while time.monotonic() < deadline:
        ros.executor.spin_once(timeout_sec=0.02)

    assert got["run"] and got["run"][-1].boundary == "membrane"
    loading = {w.step: w for w in got["walls"] if w.time >= 0}
    assert len(loading) > 20
    for w in loading.values():
        assert w.name[:4] == ["x_lo", "x_hi", "y_lo", "y_hi"]
        assert w.contact_force[0] == 0.0 and w.contact_force[1] == 0.0, w.contact_force
        for side in (0, 1):
            assert 0.0 < w.applied_force[side] <= 2 * K_MEM + 1e-12, w.applied_force
        assert w.applied_force[2] == w.applied_force[3] > 0.0
        # The membranes as the analyzer takes them: taut grains bottom to
        # top, ends on the centre line between the frozen side walls.
        assert w.membrane_tension == K_MEM
        assert w.position[0] < w.membrane_anchor_x < w.position[1]
        for chain in (w.membrane_left, w.membrane_right):
            assert len(chain) >= 2 and all(g < 64 for g in chain), list(chain)
        assert not set(w.membrane_left) & set(w.membrane_right)
    last = loading[max(loading)]
    assert last.applied_force[2] > 0.8  # the loader raised the y force
    assert [o for o in got["obs"] if o.time >= 0], "no Observables while loading"
    snap = [p for p in got["particles"] if p.time >= 0 and p.step in loading][-1]
    ys = snap.position[1::2]
    xs = snap.position[0::2]
    at = loading[snap.step]
    for chain, outward in ((at.membrane_left, -1.0), (at.membrane_right, 1.0)):
        assert all(ys[a] < ys[b] for a, b in zip(chain, chain[1:])), "bottom to top"
        # Its grains are the outermost: the chain is found at neighbour-list
        # rebuilds, between which a grain moves less than a skin (0.3 r_max).
        out = max(outward * x for x in xs)
        assert max(outward * xs[g] for g in chain) >= out - max(snap.radius)
    y_lo, y_hi = last.position[2], last.position[3]
    assert all(y_lo < y < y_hi for y in ys)
    # The frozen side walls touch no grain, even one that bulges past them.
    loaded_contacts = [c for c in got["contacts"] if c.time >= 0]
    assert loaded_contacts, "no Contacts while loading"
    for c in loaded_contacts:
        assert not [j for j, w in zip(c.j, c.is_wall) if w and j < 2], "contact with a side wall"
    # Side walls are frozen where they were at t = 0; grains may bulge past
    # them a little, but the membranes hold the sample together.
    width = last.position[1] - last.position[0]
    assert max(xs) - min(xs) < 1.5 * width


def test_membrane_in_3d_is_refused(binaries, domain_id):
    res = subprocess.run([binaries["simulator"], "--ros-args", "-p", "dim:=3",
                          "-p", "boundary:=membrane"],
                         env=dict(os.environ, ROS_DOMAIN_ID=str(domain_id)),
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 2, res.stderr
    assert "boundary" in res.stderr and "2D" in res.stderr, res.stderr
