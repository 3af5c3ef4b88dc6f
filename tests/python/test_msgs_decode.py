"""End to end: Rust (ros2-client + granular-msgs) publishes, a real rclpy
(Fast DDS) decodes with the colcon-built granular_msgs.

The Rust side is nodes/granular_msgs/examples/publish_all.rs; the expected
values below are the ones it puts in its samples.
"""

import json
import os
import statistics
import subprocess
import time

import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rclpy.serialization import serialize_message

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from granular_msgs.msg import (
    Alert,
    Contacts,
    Observables,
    ParticleStates,
    RunDescription,
    WallCommand,
    Walls,
)
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Header

RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
BEST_EFFORT = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)

SMALL_TOPICS = {
    "/test/run": (RunDescription, LATCHED),
    "/test/wall_command": (WallCommand, RELIABLE),
    "/test/particles": (ParticleStates, RELIABLE),
    "/test/contacts": (Contacts, RELIABLE),
    "/test/walls": (Walls, RELIABLE),
    "/test/observables": (Observables, RELIABLE),
    "/test/alerts": (Alert, RELIABLE),
    "/test/diagnostics": (DiagnosticArray, RELIABLE),
}
LARGE_TOPICS = {1024: "/test/particles_1024", 16384: "/test/particles_16384"}


def ros_type(cls) -> str:
    mod = cls.__module__.split(".")[0]
    return f"{mod}/msg/{cls.__name__}"


class Inbox:
    """Subscribes to topics and keeps (message, receive time ns) per topic."""

    def __init__(self, node):
        self.node = node
        self.got = {}
        self.subs = []

    def listen(self, topic, cls, qos):
        self.got[topic] = []

        def cb(msg, topic=topic):
            self.got[topic].append((msg, time.time_ns()))

        self.subs.append(self.node.create_subscription(cls, topic, cb, qos))

    def has(self, *topics, count=1):
        return all(len(self.got[t]) >= count for t in topics)

    def first(self, topic):
        return self.got[topic][0][0]


def start_publisher(processes, cargo_example, domain, seconds=60):
    exe = cargo_example("granular-msgs", "publish_all")
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), PUBLISH_ALL_SECONDS=str(seconds))
    return processes.start([exe], env)


# ----------------------------------------------------------------- schema
_IDL = {"float64": "double", "float32": "float", "bool": "boolean", "byte": "octet",
        "char": "uint8"}


def idl_type(ros_type_str: str, package: str) -> str:
    """`.msg` type as rosidl's Python get_fields_and_field_types() spells it."""
    base, arr = ros_type_str, None
    if base.endswith("]"):
        base, arr = base[:-1].split("[")
    if "/" not in base and base[0].isupper():
        base = f"{package}/{base}"
    base = _IDL.get(base, base)
    if arr is None:
        return base
    if arr == "":
        return f"sequence<{base}>"
    if arr.startswith("<="):
        return f"sequence<{base}, {arr[2:]}>"
    return f"{base}[{arr}]"


def python_class(ros_type_str: str):
    pkg, _, name = ros_type_str.split("/")
    mod = __import__(f"{pkg}.msg", fromlist=[name])
    return getattr(mod, name)


def test_generated_rust_types_match_rosidl(cargo_example):
    """Field names, order, types and constants of every Rust type equal rosidl's."""
    exe = cargo_example("granular-msgs", "publish_all")
    out = subprocess.run([exe, "--schema"], check=True, stdout=subprocess.PIPE, text=True,
                         timeout=30).stdout
    schema = json.loads(out)
    granular = {ros_type(c) for c, _ in SMALL_TOPICS.values() if c.__module__.startswith("granular")}
    assert granular <= set(schema), "publish_all --schema misses a granular_msgs type"
    for type_name, spec in schema.items():
        cls = python_class(type_name)
        pkg = type_name.split("/")[0]
        py_fields = list(cls.get_fields_and_field_types().items())
        rust_fields = [(n, idl_type(t, pkg)) for n, t in spec["fields"]]
        assert rust_fields == py_fields, type_name
        meta = type(cls)
        py_consts = getattr(meta, f"_{meta.__name__}__constants")
        # rosidl gives `byte` constants as 1-byte bytes; Rust as u8.
        py_consts = {k: (v[0] if isinstance(v, bytes) else v) for k, v in py_consts.items()}
        assert spec["constants"] == py_consts, type_name


# ----------------------------------------------------------------- decode
def test_every_type_decodes_in_rclpy(ros, processes, cargo_example):
    node = ros.node("decode_test")
    sim = ros.node("simtime_listener",
                   parameter_overrides=[Parameter("use_sim_time", value=True)])
    inbox = Inbox(node)
    for topic, (cls, qos) in SMALL_TOPICS.items():
        inbox.listen(topic, cls, qos)
    inbox.listen("/clock", Clock, RELIABLE)

    proc = start_publisher(processes, cargo_example, ros.domain)
    sizes = proc.json_event("sizes", timeout=60, spin=lambda: ros.executor.spin_once(0.02))
    ros.spin_until(lambda: inbox.has(*SMALL_TOPICS, "/clock", count=1) and
                   len(inbox.got["/clock"]) >= 3, timeout=60,
                   what="one sample on every topic and three /clock samples")

    # The Rust node and its topic types are visible in the rclpy graph.
    assert ("publish_all", "/granular_test") in node.get_node_names_and_namespaces()
    types = dict(node.get_topic_names_and_types())
    for topic, (cls, _) in SMALL_TOPICS.items():
        assert types[topic] == [ros_type(cls)]
    assert "rosgraph_msgs/msg/Clock" in types["/clock"]

    # --- RunDescription: latched (published before this subscriber existed).
    r = inbox.first("/test/run")
    assert r.config_yaml == "n: 16\ndim: 2\nseed: 42\nboundary: walls\n"
    assert (r.seed, r.n, r.dim, r.boundary, r.sync_mode) == (42, 16, 2, "walls", "lockstep")
    assert (r.dt, r.control_period) == (1.25e-4, 0.01)
    assert abs(r.stamp.sec + r.stamp.nanosec * 1e-9 - time.time()) < 120

    # --- WallCommand
    w = inbox.first("/test/wall_command")
    assert (w.stamp.sec, w.stamp.nanosec, w.sequence, w.valid_from) == (100, 200, 7, 2.5)
    assert list(w.wall) == ["x_lo", "x_hi", "y_lo", "y_hi"]
    assert list(w.force) == [0.8, 0.8, 1.6, 1.6]
    assert list(w.force_rate) == [0.0, 0.0, 1.28e-3, 1.28e-3]

    # --- ParticleStates (small)
    p = inbox.first("/test/particles")
    assert (p.step, p.time, p.dim, p.n) == (11, 0.125, 2, 3)
    assert list(p.radius) == [0.05, 0.045, 0.04]
    assert list(p.position) == [0.1, 0.11, 0.2, 0.21, 0.3, 0.31]
    assert list(p.velocity) == [0.0, -1e-3, -2e-3, -3e-3, -4e-3, -5e-3]
    assert list(p.angular_velocity) == [0.5, -0.25, 1e-9]
    assert list(p.kinetic_energy) == [1e-6, 2e-6, 3e-6]
    assert len(p.position) == p.n * p.dim

    # --- Contacts
    c = inbox.first("/test/contacts")
    assert (Contacts.CLOSED, Contacts.SLIDING) == (0, 1)
    assert (Contacts.WALL_X_HI, Contacts.WALL_Y_LO, Contacts.WALL_Z_HI) == (1, 2, 5)
    assert (c.step, c.time, c.dim) == (11, 0.125, 2)
    assert list(c.i) == [0, 0, 1, 2]
    assert list(c.j) == [1, 2, Contacts.WALL_Y_LO, Contacts.WALL_X_HI]
    assert list(c.is_wall) == [False, False, True, True]
    assert list(c.status) == [Contacts.CLOSED, Contacts.SLIDING, Contacts.SLIDING,
                              Contacts.SLIDING]
    assert list(c.normal) == [1.0, 0.0, 0.6, 0.8, 0.0, 1.0, -1.0, 0.0]
    assert list(c.normal_force) == [0.5, 0.25, 0.125, 0.0625]
    assert list(c.tangential_force) == [0.0, 0.1, -0.05, 0.0375, 0.0, 0.0, 0.0, 0.0]
    assert list(c.overlap) == [1e-4, 2e-4, 3e-4, 4e-4]
    k = len(c.i)
    assert len(c.normal) == len(c.tangential_force) == k * c.dim

    # --- Walls
    wl = inbox.first("/test/walls")
    assert (Walls.WALL_X_LO, Walls.WALL_Y_HI, Walls.WALL_Z_LO) == (0, 3, 4)
    assert (wl.step, wl.time, wl.dim) == (11, 0.125, 2)
    assert list(wl.name) == ["x_lo", "x_hi", "y_lo", "y_hi"]
    assert list(wl.position) == [0.05, 0.95, 0.04, 0.96]
    assert list(wl.velocity) == [1e-4, -1e-4, 2e-4, -2e-4]
    assert list(wl.applied_force) == [0.8, 0.8, 1.6, 1.6]
    assert list(wl.contact_force) == [0.79, 0.81, 1.59, 1.61]
    assert list(wl.length) == [0.9, 0.92]
    assert list(wl.stress) == [0.8 / 0.92, 1.6 / 0.9]
    assert wl.deviatoric_stress == 1.6 / 0.9 - 0.8 / 0.92
    assert wl.deviatoric_strain == 0.0125
    assert (list(wl.membrane_left), list(wl.membrane_right)) == ([3, 1], [2])
    assert (wl.membrane_anchor_x, wl.membrane_tension) == (0.5, 0.67)

    # --- Observables
    o = inbox.first("/test/observables")
    assert (Observables.C_TO_S, Observables.S_TO_C, Observables.C_TO_O,
            Observables.O_TO_C, Observables.S_TO_O, Observables.O_TO_S) == (0, 1, 2, 3, 4, 5)
    assert (o.step, o.time, o.f_over_f0) == (11, 0.125, 2.0)
    assert (o.kinetic_energy_translational, o.kinetic_energy_rotational,
            o.kinetic_energy_walls) == (1e-5, 2e-6, 3e-7)
    assert (o.elastic_energy, o.injected_power) == (4e-4, 5e-5)
    assert (o.contacts, o.sliding_contacts, o.wall_contacts, o.rattlers) == (30, 4, 8, 2)
    assert (o.coordination, o.packing_fraction) == (3.75, 0.8125)
    assert o.transitions.tolist() == [1, 2, 3, 4, 5, 6]
    assert o.wall_transitions.tolist() == [0, 0, 0, 0, 7, 8]
    assert o.failed is True

    # --- Alert
    a = inbox.first("/test/alerts")
    assert (Alert.INFO, Alert.WARN, Alert.ERROR) == (0, 1, 2)
    assert Alert.KIND_PRECURSOR == "precursor" and Alert.KIND_NULL_MODE == "null_mode"
    assert (a.step, a.time, a.kind, a.severity, a.value) == (
        11, 0.125, Alert.KIND_PRECURSOR, Alert.WARN, 0.15)
    assert a.message == "M_s dropped by 15 % of its maximum"

    # --- DiagnosticArray (nested sequences of nested messages)
    d = inbox.first("/test/diagnostics")
    assert d.header.frame_id == "granular"
    assert len(d.status) == 1
    s = d.status[0]
    assert (s.level, s.name, s.message, s.hardware_id) == (
        DiagnosticStatus.WARN, "publish_all", "ok", "sim")
    assert [(kv.key, kv.value) for kv in s.values] == [("n", "16384")]

    # --- /clock: rosgraph_msgs/Clock at 0.1 s steps; a use_sim_time node follows it.
    clocks = [m.clock.sec * 10**9 + m.clock.nanosec for m, _ in inbox.got["/clock"]]
    assert all(c > 0 and c % 100_000_000 == 0 for c in clocks), clocks
    assert clocks == sorted(clocks)
    ros.spin_until(lambda: sim.get_clock().now().nanoseconds > 0, timeout=10,
                   what="the use_sim_time node's clock to follow /clock")
    now_sim = sim.get_clock().now().nanoseconds
    # The sim clock's own /clock subscription may be a callback ahead of ours.
    ros.spin_until(lambda: now_sim in {m.clock.sec * 10**9 + m.clock.nanosec
                                       for m, _ in inbox.got["/clock"]},
                   timeout=10, what=f"the use_sim_time node's time {now_sim} ns on /clock")

    # --- Wire sizes: Rust's CDR encoding has rclpy's length (Fast DDS may
    # append up to 3 bytes of padding to the serialized payload; RustDDS does not).
    for key, msg in [("wall_command", w), ("particles_small", p), ("contacts", c),
                     ("walls", wl), ("observables", o), ("alert", a), ("clock", Clock())]:
        assert same_size(sizes[key], len(serialize_message(msg))), key


def same_size(rust: int, rclpy: int) -> bool:
    return 0 <= rclpy - rust < 4


# ----------------------------------------------------------------- large
def expected_large(n):
    k = np.arange(n)
    i = np.arange(2 * n)
    return {
        "radius": 0.004 + (k % 7).astype(np.float64) * 1e-4,
        "position": i.astype(np.float64) * 1e-4,
        "velocity": -(i.astype(np.float64)) * 1e-6,
        "angular_velocity": k.astype(np.float64) * 0.5,
        "kinetic_energy": k.astype(np.float64) * 1e-9,
    }


SAMPLES = int(os.environ.get("GRANULAR_LATENCY_SAMPLES", "30"))


def test_large_particle_states_best_effort(ros, processes, cargo_example, record_property):
    """n = 1024 and 16384 (2D) arrive intact over best-effort; latency measured."""
    assert "sockets_size" in os.environ.get("FASTDDS_BUILTIN_TRANSPORTS", "")
    node = ros.node("large_test")
    inbox = Inbox(node)
    for topic in LARGE_TOPICS.values():
        inbox.listen(topic, ParticleStates, BEST_EFFORT)
    # The small topics too, so that publish_all's wait for matches ends.
    for topic, (cls, qos) in SMALL_TOPICS.items():
        inbox.listen(topic, cls, qos)

    proc = start_publisher(processes, cargo_example, ros.domain, seconds=SAMPLES * 0.1 + 60)
    sizes = proc.json_event("sizes", timeout=60, spin=lambda: ros.executor.spin_once(0.02))
    ros.spin_until(lambda: all(node.count_publishers(t) >= 1 for t in LARGE_TOPICS.values()),
                   timeout=30, what="large-topic publishers to be discovered")
    # Count only samples after the first one of each stream (discovery done).
    for t in LARGE_TOPICS.values():
        ros.spin_until(lambda t=t: inbox.has(t), timeout=30, what=f"a first sample on {t}")
        inbox.got[t] = inbox.got[t][-1:]
    ros.spin_until(lambda: inbox.has(*LARGE_TOPICS.values(), count=SAMPLES + 1),
                   timeout=SAMPLES * 0.1 * 3 + 10, what=f"{SAMPLES} samples per large topic")

    report = {}
    for n, topic in LARGE_TOPICS.items():
        got = inbox.got[topic]
        msgs = [m for m, _ in got]
        steps = [m.step for m in msgs]
        assert steps == sorted(steps) and len(set(steps)) == len(steps)
        m = msgs[-1]
        assert (m.dim, m.n, m.time) == (2, n, 0.1 * m.step)
        exp = expected_large(n)
        for field, want in exp.items():
            have = np.frombuffer(getattr(m, field), dtype=np.float64)
            assert have.shape == want.shape, (n, field)
            assert np.array_equal(have, want), (n, field)
        wire = len(serialize_message(m))
        assert same_size(sizes[f"particles_{n}"], wire)
        lat_ms = [(t_rx - (mm.stamp.sec * 10**9 + mm.stamp.nanosec)) / 1e6 for mm, t_rx in got[1:]]
        assert all(x >= 0 for x in lat_ms), lat_ms
        # Steps span tells how many were sent: best-effort over loopback should lose few.
        sent = steps[-1] - steps[0] + 1
        report[n] = {
            "bytes": wire,
            "received": len(msgs),
            "sent": sent,
            "latency_ms_median": round(statistics.median(lat_ms), 3),
            "latency_ms_p90": round(sorted(lat_ms)[int(0.9 * (len(lat_ms) - 1))], 3),
            "latency_ms_max": round(max(lat_ms), 3),
        }
        assert len(msgs) >= 0.9 * sent, report[n]
    print("\nParticleStates 2D, Rust -> rclpy, best-effort, 10 Hz:")
    for n, r in report.items():
        print(f"  n={n:6d}: {r}")
        record_property(f"particles_{n}", json.dumps(r))
    out = os.environ.get("GRANULAR_MSGS_REPORT")
    if out:
        with open(out, "w") as f:
            json.dump(report, f, indent=2)
