"""The simulator and loader nodes (Rust, ros2-client) seen from a real rclpy.

- rclpy discovers `simulator` and `loader` by name; the loader drives the
  simulator; the simulator logs to /rosout;
- an rclpy controller replaces the loader and drives the simulator in
  lockstep with a protocol of its own (a force step on the y walls): the
  walls follow it, and the same seed + controller give the same run;
- `-r __ns:=/testns` puts the topics under /testns;
- a bad params file makes the simulator exit 2 naming file and key;
- an invalid command (NaN) is rejected and the run goes on with the last
  valid one;
- free mode applies a command extrapolated by its rate;
- the save_state service saves the state on request (and refuses a path it
  cannot write, the run going on); a run resumed from it continues bit for bit.

Small runs: N = 16, preparation from t = -2 (about a second each).
"""

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from granular_msgs.msg import Observables, RunDescription, WallCommand, Walls
from granular_msgs.srv import SaveState
from rcl_interfaces.msg import Log
from rosgraph_msgs.msg import Clock

REPO = Path(__file__).resolve().parents[2]
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
ROSOUT = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.TRANSIENT_LOCAL)
SMALL_RUN = ["-p", "n:=16", "-p", "seed:=3", "-p", "preparation.t_start:=-2.0"]
Y = slice(2, 4)  # y_lo, y_hi in the canonical wall order


def env_for(domain):
    return dict(os.environ, ROS_DOMAIN_ID=str(domain))


def start(processes, binaries, domain, name, *ros_args):
    return processes.start([binaries[name], "--ros-args", *ros_args], env_for(domain))


def wait_exit(ros, proc, timeout):
    """Spins until the process has exited; returns its status."""
    ros.spin_until(lambda: proc.popen.poll() is not None, timeout, f"{proc.args[0]} to exit")
    return proc.popen.returncode


def lockstep_stats(proc):
    """The simulator's closing log line about lockstep waits, if any."""
    for line in proc.stderr_tail:
        if "lockstep:" in line:
            return line.strip()
    return None


class Controller:
    """An rclpy controller: answers every new Walls state (t >= 0) with the
    command `protocol(t, walls)` valid from t, for the y walls."""

    def __init__(self, ros, protocol, ns=""):
        self.node = ros.node(f"test_controller_{int(time.time() * 1e6) % 10**9}")
        self.protocol = protocol
        self.walls = []        # every Walls message, re-published ones included
        self.commands = {}     # step -> WallCommand sent for it
        self.run = []
        self.pub = self.node.create_publisher(WallCommand, f"{ns}/wall_command", RELIABLE)
        self.node.create_subscription(Walls, f"{ns}/walls", self.on_walls, RELIABLE)
        self.node.create_subscription(RunDescription, f"{ns}/run", self.run.append, LATCHED)

    def on_walls(self, w):
        self.walls.append(w)
        if w.time < 0:
            return
        if w.step not in self.commands:
            cmd = WallCommand()
            cmd.stamp = self.node.get_clock().now().to_msg()
            cmd.sequence = len(self.commands) + 1
            cmd.valid_from = w.time
            cmd.wall = ["y_lo", "y_hi"]
            force, rate = self.protocol(w.time, w)
            cmd.force = [force, force]
            cmd.force_rate = [rate, rate]
            self.commands[w.step] = cmd
        self.pub.publish(self.commands[w.step])

    def close(self, ros):
        ros.executor.remove_node(self.node)
        ros.nodes.remove(self.node)
        self.node.destroy_node()

    def states(self):
        """One Walls per step, in order (drops re-publications)."""
        seen, out = set(), []
        for w in self.walls:
            if w.step not in seen:
                seen.add(w.step)
                out.append(w)
        return out


def force_step(t, _w):
    return (0.8, 0.0) if t < 1.0 else (1.6, 0.0)


def run_controlled(ros, processes, binaries, protocol, t_end=3.0, extra=()):
    domain = ros.domain
    ctl = Controller(ros, protocol)
    sim = start(processes, binaries, domain, "simulator", *SMALL_RUN,
                "-p", f"t_end:={t_end}", *extra)
    rc = wait_exit(ros, sim, 60)
    assert rc == 0, "".join(sim.stderr_tail)
    # Let the last samples arrive.
    deadline = time.monotonic() + 1.0
    while time.monotonic() < deadline:
        ros.executor.spin_once(timeout_sec=0.02)
    return ctl, sim


def test_nodes_discovered_and_loader_drives_simulator(ros, processes, binaries):
    probe = ros.node("probe")
    logs, observables, clock = [], [], []
    probe.create_subscription(Log, "/rosout", logs.append, ROSOUT)
    probe.create_subscription(Observables, "/observables", observables.append, RELIABLE)
    probe.create_subscription(Clock, "/clock", clock.append, RELIABLE)
    # Lockstep: the simulator waits for its first command, so it is still
    # there when listed; then the loader drives it to t_end.
    sim = start(processes, binaries, ros.domain, "simulator", *SMALL_RUN, "-p", "t_end:=30.0")
    listed = lambda name: (name, "/") in probe.get_node_names_and_namespaces()  # noqa: E731
    ros.spin_until(lambda: listed("simulator"), 20, "simulator in the ROS graph")
    start(processes, binaries, ros.domain, "loader", "-p", "alpha:=0.02")
    ros.spin_until(lambda: listed("loader"), 20, "loader in the ROS graph")
    topics = dict(probe.get_topic_names_and_types())
    assert topics.get("/walls") == ["granular_msgs/msg/Walls"]
    assert "granular_msgs/msg/WallCommand" in topics.get("/wall_command", [])
    assert "rosgraph_msgs/msg/Clock" in topics.get("/clock", [])
    assert rc_ok(wait_exit(ros, sim, 60), sim)

    loaded = [o for o in observables if o.time > 5.0]
    assert loaded, "no observables during loading"
    # Linear protocol f0 + alpha (t - ramp/2) after the ramp (0.025 f0 / alpha = 1).
    last = loaded[-1]
    expected = (0.8 + 0.02 * (last.time - 0.5)) / 0.8
    assert last.f_over_f0 == pytest.approx(expected, rel=1e-9)
    assert clock and clock[-1].clock.sec >= 29
    assert any(l.name == "simulator" and "t_end" in l.msg for l in logs), \
        [(l.name, l.msg) for l in logs]


def rc_ok(rc, proc):
    assert rc == 0, "".join(proc.stderr_tail)
    return True


def test_rclpy_controller_drives_lockstep(ros, processes, binaries):
    ctl, sim = run_controlled(ros, processes, binaries, force_step)
    run = ctl.run[0]
    assert (run.n, run.dim, run.sync_mode, run.boundary) == (16, 2, "lockstep", "walls")
    assert "ros__parameters" in run.config_yaml
    states = ctl.states()
    loading = [w for w in states if w.time >= 0]
    assert loading[0].time == 0.0 and loading[-1].time >= 3.0
    steps_per_period = round(run.control_period / run.dt)
    # Lockstep: exactly one control period between states, none skipped.
    assert all(b.step - a.step == steps_per_period for a, b in zip(loading, loading[1:]))
    for prev, w in zip(loading, loading[1:]):
        commanded = ctl.commands[prev.step].force[0]
        assert list(w.applied_force[Y]) == [commanded, commanded], (w.time, commanded)
        assert list(w.applied_force[:2]) == [0.8, 0.8]
    # The box answers the step: L_y shrinks once the y force doubles.
    before = [w.length[1] for w in loading if w.time < 1.0][-1]
    assert loading[-1].length[1] < before
    print("simulator:", lockstep_stats(sim))

    # Same seed, config and controller: the same run, bit for bit.
    ctl.close(ros)
    ctl2, _ = run_controlled(ros, processes, binaries, force_step)
    again = [w for w in ctl2.states() if w.time >= 0]
    assert [(w.step, list(w.position), list(w.velocity)) for w in again] == \
           [(w.step, list(w.position), list(w.velocity)) for w in loading]


def test_namespace_remapping(ros, processes, binaries):
    probe = ros.node("probe_ns")
    walls = []
    probe.create_subscription(Walls, "/testns/walls", walls.append, RELIABLE)
    ns = ["-r", "__ns:=/testns"]
    start(processes, binaries, ros.domain, "simulator", *SMALL_RUN, "-p", "t_end:=5.0", *ns)
    listed = lambda name: (name, "/testns") in probe.get_node_names_and_namespaces()  # noqa: E731
    ros.spin_until(lambda: listed("simulator"), 20, "simulator in /testns")
    start(processes, binaries, ros.domain, "loader", *ns)
    ros.spin_until(lambda: listed("loader"), 20, "loader in /testns")
    ros.spin_until(lambda: any(w.time > 1.0 for w in walls), 30, "walls on /testns/walls")
    topics = dict(probe.get_topic_names_and_types())
    for t in ("walls", "wall_command", "observables", "run", "particles", "contacts"):
        assert f"/testns/{t}" in topics, sorted(topics)
        assert f"/{t}" not in topics, sorted(topics)


def test_bad_params_file_exits_2(tmp_path, binaries, domain_id):
    cases = {
        "preparation:\n      t_strat: -2.0": "preparation.t_strat",
        "kn: -1.0": "kn",
        "sync_mode: fast": "sync_mode",
        "preparation:\n      t_start: -2.0\n      t_global_end: -3.0": "preparation.t_global_end",
    }
    for body, key in cases.items():
        f = tmp_path / "bad.yaml"
        f.write_text(f"simulator:\n  ros__parameters:\n    {body}\n")
        t0 = time.monotonic()
        res = subprocess.run([binaries["simulator"], "--ros-args", "--params-file", str(f)],
                             env=env_for(domain_id), capture_output=True, text=True, timeout=30)
        assert res.returncode == 2, (body, res.stderr)
        assert f"`{key}`" in res.stderr and str(f) in res.stderr, res.stderr
        assert time.monotonic() - t0 < 5, "must fail before running anything"
    res = subprocess.run([binaries["loader"], "--ros-args", "-p", "protocol:=sideways"],
                         env=env_for(domain_id), capture_output=True, text=True, timeout=30)
    assert res.returncode == 2 and "`protocol`" in res.stderr, res.stderr


def test_invalid_command_is_rejected_and_run_continues(ros, processes, binaries):
    probe = ros.node("probe_log")
    logs = []
    probe.create_subscription(Log, "/rosout", logs.append, ROSOUT)

    def protocol(t, _w):
        if 0.95 < t < 1.05:
            return float("nan"), 0.0
        return (1.0, 0.0) if t < 1.0 else (1.2, 0.0)

    ctl, sim = run_controlled(ros, processes, binaries, protocol, t_end=2.0)
    loading = [w for w in ctl.states() if w.time >= 0]
    assert loading[-1].time >= 2.0, "the run did not go on"
    after_nan = [w for w in loading if 1.05 < w.time < 1.15]
    assert after_nan and list(after_nan[0].applied_force[Y]) == [1.0, 1.0], \
        "the last valid command must stay in force"
    assert list(loading[-1].applied_force[Y]) == [1.2, 1.2]
    rejected = [l for l in logs if l.name == "simulator" and "rejected" in l.msg]
    assert rejected and rejected[0].level == Log.WARN and "not finite" in rejected[0].msg
    assert any("rejected" in line for line in sim.stderr_tail)


def test_free_mode_extrapolates_command(ros, processes, binaries):
    probe = ros.node("probe_free")
    walls = []
    probe.create_subscription(Walls, "/walls", walls.append, RELIABLE)
    pub = probe.create_publisher(WallCommand, "/wall_command", RELIABLE)
    sim = start(processes, binaries, ros.domain, "simulator", *SMALL_RUN,
                "-p", "sync_mode:=free", "-p", "t_end:=400.0")
    ros.spin_until(lambda: any(w.time > 0 for w in walls), 30, "free-running walls")
    ros.spin_until(lambda: pub.get_subscription_count() > 0, 10, "command subscriber")
    t0 = walls[-1].time + 50.0  # a command for the near future (about 1 s ahead)
    cmd = WallCommand(valid_from=t0, wall=["y_lo", "y_hi"], force=[0.9, 0.9],
                      force_rate=[0.001, 0.001])
    pub.publish(cmd)
    assert rc_ok(wait_exit(ros, sim, 60), sim)
    later = [w for w in walls if w.time > t0 + 1.0]
    assert later, f"no state after t0 = {t0}"
    for w in later[::50]:
        expected = 0.9 + 0.001 * (w.time - t0)
        assert w.applied_force[2] == pytest.approx(expected, rel=1e-12)
        assert w.applied_force[0] == 0.8


def test_prepared_packing_saved_and_loaded_gives_the_same_loading(ros, processes, binaries, tmp_path):
    """Prepare once, load many times: `dem prepare` writes the packing the
    simulator would prepare; loading it (packing_file) gives the same loading
    run, bit for bit, as preparing in the simulator. With another mu the same
    packing loads and runs on differently."""
    pack = tmp_path / "packing.json"
    dem = binaries["dem"]
    subprocess.run([dem, "prepare", "--n", "16", "--seed", "3", "--t-start", "-2.0", "--out", pack],
                   check=True, stdout=subprocess.DEVNULL)
    prepared, _ = run_controlled(ros, processes, binaries, force_step)
    ctl_p = [(w.time, list(w.position), list(w.velocity), list(w.contact_force))
             for w in prepared.states() if w.time >= 0]
    prepared.close(ros)
    loaded, sim = run_controlled(ros, processes, binaries, force_step,
                                 extra=("-p", f"packing_file:={pack}"))
    ctl_l = [(w.time, list(w.position), list(w.velocity), list(w.contact_force))
             for w in loaded.states() if w.time >= 0]
    assert len(ctl_l) == len(ctl_p) > 20
    assert ctl_l == ctl_p
    loaded.close(ros)
    other, _ = run_controlled(ros, processes, binaries, force_step,
                              extra=("-p", f"packing_file:={pack}", "-p", "mu:=0.1"))
    ctl_o = [(w.time, list(w.position)) for w in other.states() if w.time >= 0]
    assert ctl_o[0] == (ctl_p[0][0], ctl_p[0][1])       # the same packing at t = 0 ...
    assert ctl_o[-1][1] != ctl_p[-1][1]                 # ... loaded with less friction


def test_resumed_state_continues_as_the_uninterrupted_run(ros, processes, binaries, tmp_path):
    """save_state mid-loading (t = 1.5, springs stretched), then resume_file:
    the resumed run's Walls equal the uninterrupted run's, bit for bit,
    step numbers and strain included."""
    state = tmp_path / "state.bin"
    full, sim = run_controlled(ros, processes, binaries, force_step, t_end=3.0,
                               extra=("-p", f"save_state:={state}", "-p", "save_state_at:=1.5"))
    assert state.exists(), "".join(sim.stderr_tail)
    key = lambda w: (w.step, w.time, list(w.position), list(w.velocity),  # noqa: E731
                     list(w.contact_force), list(w.applied_force), w.deviatoric_strain)
    whole = [key(w) for w in full.states() if w.time >= 1.5]
    full.close(ros)
    resumed, _ = run_controlled(ros, processes, binaries, force_step, t_end=3.0,
                                extra=("-p", f"resume_file:={state}"))
    again = [key(w) for w in resumed.states() if w.time >= 0]
    assert again[0][1] >= 1.5 and len(again) > 10
    assert again == whole
    assert resumed.run[0].n == 16


class SavingController(Controller):
    """A Controller that, at the first state with t >= `at`, holds its answer
    and first calls ~/save_state with each of `paths` in turn, then answers."""

    def __init__(self, ros, protocol, at, paths):
        super().__init__(ros, protocol)
        self.client = self.node.create_client(SaveState, "/simulator/save_state")
        self.at, self.paths = at, list(paths)
        self.responses, self.pending, self.held = [], False, None

    def on_walls(self, w):
        if w.time >= self.at and len(self.responses) < len(self.paths):
            self.walls.append(w)
            self.held = self.held or w
            # Lockstep re-sends the state each second: retry until discovered.
            if not self.pending and self.client.service_is_ready():
                self.pending = True
                req = SaveState.Request(path=str(self.paths[len(self.responses)]))
                self.client.call_async(req).add_done_callback(self.on_saved)
            return
        super().on_walls(w)

    def on_saved(self, future):
        self.responses.append(future.result())
        self.pending = False
        if len(self.responses) < len(self.paths):
            req = SaveState.Request(path=str(self.paths[len(self.responses)]))
            self.pending = True
            self.client.call_async(req).add_done_callback(self.on_saved)
        else:
            super().on_walls(self.held)


def test_save_state_service_saves_on_request_and_resumes(ros, processes, binaries, tmp_path):
    """Mid-loading, an rclpy client asks ~/save_state first for a path it
    cannot write (refused with the reason, the run goes on) and then for a
    good one, while lockstep holds the state: the response names the held
    step, and a run resumed from the file continues bit for bit as this one."""
    state = tmp_path / "on_request.bin"
    bad = tmp_path / "no_such_dir" / "state.bin"
    ctl = SavingController(ros, force_step, at=1.5, paths=[bad, state])
    sim = start(processes, binaries, ros.domain, "simulator", *SMALL_RUN, "-p", "t_end:=3.0")
    rc = wait_exit(ros, sim, 90)
    assert rc == 0, "".join(sim.stderr_tail)
    refused, saved = ctl.responses
    assert not refused.success and str(bad) in refused.message, refused
    assert saved.success and saved.message == "", saved
    assert saved.path == str(state) and state.exists()
    assert (saved.step, saved.time) == (ctl.held.step, ctl.held.time)
    assert (refused.step, refused.time) == (saved.step, saved.time)
    key = lambda w: (w.step, w.time, list(w.position), list(w.velocity),  # noqa: E731
                     list(w.contact_force), list(w.applied_force), w.deviatoric_strain)
    whole = [key(w) for w in ctl.states() if w.step >= saved.step]
    assert whole[-1][1] >= 3.0 - 1e-9  # the run went on to t_end after the refusal
    ctl.close(ros)
    resumed, _ = run_controlled(ros, processes, binaries, force_step, t_end=3.0,
                                extra=("-p", f"resume_file:={state}"))
    again = [key(w) for w in resumed.states() if w.time >= 0]
    assert again[0][0] == saved.step and len(again) > 10
    assert again == whole


def test_checkpoint_script_keeps_the_newest_states(ros, processes, binaries, tmp_path):
    """scripts/checkpoint.py against a loader-driven run: saves every period
    through ~/save_state, names each file by the step saved, keeps 2."""
    sim = start(processes, binaries, ros.domain, "simulator", *SMALL_RUN, "-p", "t_end:=100000.0")
    start(processes, binaries, ros.domain, "loader", "-p", "alpha:=0.0")
    ck = processes.start([sys.executable, REPO / "scripts" / "checkpoint.py",
                          "--service", "/simulator/save_state", "--dir", tmp_path,
                          "--period", "0.3", "--keep", "2"], env_for(ros.domain))
    saved = [ck.json_event("saved", 60) for _ in range(4)]
    ck.stop()
    steps = [e["step"] for e in saved]
    assert steps == sorted(steps) and len(set(steps)) == 4, steps
    assert all(e["time"] >= 0 for e in saved)
    files = sorted(tmp_path.glob("state_*.bin"))
    assert [f.name for f in files] == sorted(f"state_{s}.bin" for s in steps[-2:]), files
    assert sim.popen.poll() is None, "the run went on while checkpointed"


def test_bad_resume_file_exits_2(tmp_path, binaries, domain_id):
    bad = tmp_path / "state.bin"
    bad.write_bytes(b"not a state")
    res = subprocess.run([binaries["simulator"], "--ros-args", "-p", f"resume_file:={bad}"],
                         env=env_for(domain_id), capture_output=True, text=True, timeout=60)
    assert res.returncode == 2
    assert "resume_file" in res.stderr and str(bad) in res.stderr, res.stderr


def test_lockstep_pauses_without_controller_and_resumes(ros, processes, binaries):
    """The controller falls silent at t >= 1 for longer than command_timeout_s:
    the simulator says it paused (/rosout), waits, and when the controller
    answers again goes on from the same step; nothing is lost or repeated:
    the run equals one that never paused, bit for bit."""
    logs = []
    ros.node("rosout_listener").create_subscription(Log, "/rosout", logs.append, ROSOUT)
    silent = {"from": None}

    class Silent(Controller):
        def on_walls(self, w):
            if w.time >= 1.0 and silent["from"] is None:
                silent["from"] = time.monotonic()
            if silent["from"] is not None and time.monotonic() - silent["from"] < 3.0:
                self.walls.append(w)   # seen, not answered
                return
            super().on_walls(w)

    ctl = Silent(ros, force_step)
    sim = start(processes, binaries, ros.domain, "simulator", *SMALL_RUN, "-p", "t_end:=3.0",
                "-p", "command_timeout_s:=1.0")
    assert wait_exit(ros, sim, 90) == 0, "".join(sim.stderr_tail)
    ros.spin_until(lambda: any("resuming" in m.msg for m in logs), 10, "the resume on /rosout")
    # (The first state may pause too, while the controller is discovered.)
    paused = [m.msg for m in logs if "paused, waiting for a controller" in m.msg
              and "t = 0.000000" not in m.msg]
    assert len(paused) == 1, [m.msg for m in logs]
    states = [w for w in ctl.states() if w.time >= 0]
    run = ctl.run[0]
    per = round(run.control_period / run.dt)
    assert all(b.step - a.step == per for a, b in zip(states, states[1:]))
    assert states[-1].time >= 3.0
    ctl.close(ros)
    steady, _ = run_controlled(ros, processes, binaries, force_step)
    assert [(w.step, list(w.position)) for w in steady.states() if w.time >= 0] == \
           [(w.step, list(w.position)) for w in states]
