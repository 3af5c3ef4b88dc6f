"""Bad wall commands (issue 7, item 1), seen from rclpy against the real simulator.

For each kind of bad command (NaN, infinite, negative, above the configured
`max_wall_force`, an unknown wall, valid_from in the past) an rclpy controller
answers one state (t = 1.0) of a short lockstep run (N = 16) with it. The
simulator must reject it, log the reason to /rosout, count it under that
reason in /diagnostics, and go on: the walls follow, step by step, the last
valid command the controller sent.
"""

import math
import time

import pytest
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from diagnostic_msgs.msg import DiagnosticArray
from granular_msgs.msg import WallCommand, Walls
from rcl_interfaces.msg import Log

from test_simulator_loader import SMALL_RUN, Y, start, wait_exit

RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST)
ROSOUT = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.TRANSIENT_LOCAL)
BAD_AT = 1.0  # the state answered with the bad command: the one within 0.05 of it


def is_bad_state(t):
    return abs(t - BAD_AT) < 0.05

# kind -> (how the bad command differs from the valid one, reason key, extra simulator args)
KINDS = {
    "nan": (dict(force=[math.nan, math.nan]), "not_finite", ()),
    "infinite": (dict(force_rate=[math.inf, 0.0]), "not_finite", ()),
    "negative": (dict(force=[-0.5, -0.5]), "negative", ()),
    "above_limit": (dict(force=[2.5, 2.5]), "above_limit", ("-p", "max_wall_force:=2.0")),
    "unknown_wall": (dict(wall=["y_lo", "w_hi"]), "unknown_wall", ()),
    "past": (dict(valid_from=BAD_AT - 0.3, force=[1.5, 1.5]), "in_the_past", ()),
}


def protocol(t):
    return 1.0 if t < BAD_AT - 0.05 else 1.2


class BadController:
    """Answers every state with the valid command `protocol(t)`, except the
    state at BAD_AT: the bad command, followed (for `past`, which does not
    answer the state) by the valid one."""

    def __init__(self, ros, kind):
        self.node = ros.node("bad_controller")
        self.change, self.reason, _ = KINDS[kind]
        self.kind = kind
        self.sent = {}          # step -> [WallCommand, ...] answered for it
        self.valid_force = {}   # step -> force of the valid command sent for it
        self.walls = []
        self.bad_sent = 0
        self.pub = self.node.create_publisher(WallCommand, "/wall_command", RELIABLE)
        self.node.create_subscription(Walls, "/walls", self.on_walls, RELIABLE)

    def on_walls(self, w):
        self.walls.append(w)
        if w.time < 0:
            return
        if w.step not in self.sent:
            f = protocol(w.time)
            good = WallCommand(valid_from=w.time, wall=["y_lo", "y_hi"], force=[f, f],
                               force_rate=[0.0, 0.0], sequence=len(self.sent) + 1)
            if is_bad_state(w.time):
                bad = WallCommand(valid_from=good.valid_from, wall=list(good.wall),
                                  force=list(good.force), force_rate=list(good.force_rate),
                                  sequence=good.sequence)
                for k, v in self.change.items():
                    setattr(bad, k, v)
                self.sent[w.step] = [bad]
                if self.kind == "past":
                    self.sent[w.step].append(good)
                    self.valid_force[w.step] = f
            else:
                self.sent[w.step] = [good]
                self.valid_force[w.step] = f
        for c in self.sent[w.step]:
            c.stamp = self.node.get_clock().now().to_msg()
            self.pub.publish(c)
        if is_bad_state(w.time):
            self.bad_sent += 1

    def states(self):
        seen, out = set(), []
        for w in self.walls:
            if w.time >= 0 and w.step not in seen:
                seen.add(w.step)
                out.append(w)
        return out

    def republished(self):
        return len([w for w in self.walls if w.time >= 0]) > len(self.states())


def command_status(arrays):
    """The simulator's last wall-command status: {key: int or str}."""
    statuses = [s for a in arrays for s in a.status if s.name == "simulator: wall commands"]
    assert statuses, "no wall-command status on /diagnostics"
    last = max(statuses, key=lambda s: int({v.key: v.value for v in s.values}["received"]))
    vals = {v.key: v.value for v in last.values}
    return last, {k: (int(v) if v.isdigit() else v) for k, v in vals.items()}


@pytest.mark.parametrize("kind", list(KINDS))
def test_bad_command_rejected_counted_and_run_continues(ros, processes, binaries, kind):
    probe = ros.node("probe_diag")
    logs, diags = [], []
    probe.create_subscription(Log, "/rosout", logs.append, ROSOUT)
    probe.create_subscription(DiagnosticArray, "/diagnostics", diags.append, RELIABLE)
    ctl = BadController(ros, kind)
    reason = ctl.reason
    sim = start(processes, binaries, ros.domain, "simulator", *SMALL_RUN,
                "-p", "t_end:=1.5", *KINDS[kind][2])
    rc = wait_exit(ros, sim, 60)
    assert rc == 0, "".join(sim.stderr_tail)
    deadline = time.monotonic() + 1.0
    while time.monotonic() < deadline:
        ros.executor.spin_once(timeout_sec=0.02)

    # The run went on to t_end, every state answered by the last valid command.
    states = ctl.states()
    assert states and states[-1].time >= 1.5, "the run did not go on"
    assert len([w for w in states if is_bad_state(w.time)]) == 1
    last_valid = None
    for prev, w in zip(states, states[1:]):
        last_valid = ctl.valid_force.get(prev.step, last_valid)
        assert list(w.applied_force[Y]) == [last_valid, last_valid], (kind, w.time)
    after = [w for w in states if w.time > BAD_AT + 0.05][0]
    expected = 1.2 if kind == "past" else 1.0  # past: the valid answer sent after it
    assert list(after.applied_force[Y]) == [expected, expected]

    # Logged to /rosout with the reason.
    rejected = [l for l in logs if l.name == "simulator" and "rejected wall command" in l.msg]
    assert rejected, [(l.name, l.msg) for l in logs]
    assert rejected[0].level == Log.WARN and f"{reason}:" in rejected[0].msg, rejected[0].msg

    # Counted under its reason on /diagnostics.
    status, values = command_status(diags)
    assert status.level == status.WARN
    assert values[f"rejected.{reason}"] >= 1, values
    assert values["accepted"] + values["rejected"] == values["received"]
    for key, n in values.items():
        if key.startswith("rejected.") and key not in (f"rejected.{reason}", "rejected.in_the_past"):
            assert n == 0, (key, values)
    if not ctl.republished():
        # No state was re-sent (the usual case): exactly the bad commands sent.
        assert values[f"rejected.{reason}"] == ctl.bad_sent == 1, values
        assert values["rejected"] == 1, values
    assert f"{reason}:" in values["last_rejection"]
