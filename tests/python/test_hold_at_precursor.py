"""scripts/examples/hold_at_precursor.py, the template user controller, over DDS.

The simulator (lockstep, N = 16) is driven by the example script run as its
own process; this test plays the alert source: a failure Alert (another kind,
which must not start the hold) and then two precursor Alerts. The y walls
must follow f0 + alpha t exactly until the first precursor alert and hold
one force from then on; the second precursor changes nothing.
"""

import sys
from pathlib import Path

from granular_msgs.msg import Alert, Walls

from test_simulator_loader import RELIABLE, SMALL_RUN, Y, env_for, start

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "scripts" / "examples" / "hold_at_precursor.py"
ALPHA = 0.05


def test_example_holds_at_first_precursor(ros, processes, binaries):
    probe = ros.node("hold_probe")
    walls = []
    probe.create_subscription(Walls, "/walls", walls.append, RELIABLE)
    alerts = probe.create_publisher(Alert, "/alerts", RELIABLE)
    ctl = processes.start([sys.executable, EXAMPLE, "--ros-args", "-p", f"alpha:={ALPHA}"],
                          env_for(ros.domain))
    listed = lambda n: (n, "/") in probe.get_node_names_and_namespaces()  # noqa: E731
    ros.spin_until(lambda: listed("hold_at_precursor"), 30, "the example in the ROS graph")
    sim = start(processes, binaries, ros.domain, "simulator", *SMALL_RUN, "-p", "t_end:=1000.0")

    def alert(kind, t):
        a = Alert(kind=kind, time=t, severity=Alert.WARN, value=0.5, message=f"test {kind}")
        a.stamp = probe.get_clock().now().to_msg()
        alerts.publish(a)

    def y_forces():
        """(time, [f_y_lo, f_y_hi]) per step, in order; re-sent Walls share a step."""
        by_step = {w.step: w for w in walls if w.time >= 0}
        return [(by_step[s].time, list(by_step[s].applied_force[Y])) for s in sorted(by_step)]

    def first_hold():
        f = y_forces()
        return next((t for (t, a), (_, b) in zip(f, f[1:]) if a == b), None)

    ros.spin_until(lambda: walls and walls[-1].time >= 1.0, 60, "loading to t = 1")
    alert(Alert.KIND_FAILURE, walls[-1].time)
    ros.spin_until(lambda: walls[-1].time >= 3.0, 60, "loading to t = 3")
    t_alert = walls[-1].time
    alert(Alert.KIND_PRECURSOR, t_alert)
    ros.spin_until(lambda: first_hold() is not None, 60, "the y force to stop rising")
    t_second = walls[-1].time
    alert(Alert.KIND_PRECURSOR, t_second)
    ros.spin_until(lambda: walls[-1].time >= t_second + 5.0, 60, "5 T of holding")
    assert sim.popen.poll() is None, "".join(sim.stderr_tail)
    assert any("holding the y walls" in line for line in ctl.stderr_tail), ctl.stderr_tail

    forces = y_forces()
    t_hold = first_hold()
    # Not before the precursor alert was sent (the failure alert at t = 1 is ignored) ...
    assert t_alert <= t_hold <= t_second, (t_alert, t_hold, t_second)
    # The simulator's default f0 (SMALL_RUN keeps it); the probe may have
    # matched only after the state at t = 0 was published.
    f0 = 0.8
    for t, f in forces:
        if t <= t_hold:   # ... linear until then, as commanded (the walls report f(t)) ...
            assert abs(f[0] - (f0 + ALPHA * t)) < 1e-9 and f[0] == f[1], (t, f)
    # ... and one force from then on, through the second precursor alert.
    hold = [f for t, f in forces if t >= t_hold]
    assert len(hold) > 40 and all(f == hold[0] for f in hold), hold[:3]
    assert hold[0][0] > f0 + ALPHA * 3.0 - 1e-9
    # The box answers: the y walls moved in while loading.
    by_step = {w.step: w for w in walls if w.time >= 0}
    assert by_step[max(by_step)].length[1] < by_step[min(by_step)].length[1]
