#!/usr/bin/env python3
"""A user's loading controller in rclpy, in place of the `loader` node.

It loads the y walls linearly, f(t) = f0 + alpha t (model.md sec. 5, the x
walls keep f0), and at the first precursor Alert from the analyzer it holds
the y force where it is: a creep test started by the first warning sign.

It follows the simulator's command contract (README, "Replacing the loader"):
every Walls state at t >= 0 is answered by one WallCommand valid from that
state's time, so in lockstep mode the simulator waits for it. Re-sent Walls
(same step) get the same command again. Copy it and change `force_at` to make
your own protocol.

    . .venv-ros/bin/activate && . msgs_ws/install/setup.bash
    target/release/simulator --ros-args --params-file config/biaxial_256.yaml &
    target/release/analyzer &
    python3 scripts/examples/hold_at_precursor.py --ros-args -p alpha:=0.0128

Parameters (`--ros-args -p name:=value`):
  alpha       df/dt of the y walls before the hold [p L / T]      (0.0128)
  f0          force at t = 0 [p L]; 0: the y walls' force at t = 0 (0.0)
  hold_kind   Alert kind that starts the hold                    ("precursor")
  hold_for    sim time to hold before exiting; 0: hold until stopped (0.0)
"""

import sys

import rclpy
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from granular_msgs.msg import Alert, WallCommand, Walls

RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST)
Y_WALLS = ["y_lo", "y_hi"]


class HoldAtPrecursor(Node):
    def __init__(self):
        super().__init__("hold_at_precursor")
        self.alpha = self.declare_parameter("alpha", 0.0128).value
        self.f0 = self.declare_parameter("f0", 0.0).value
        self.hold_kind = self.declare_parameter("hold_kind", "precursor").value
        self.hold_for = self.declare_parameter("hold_for", 0.0).value
        self.held_force = None      # the y force once holding
        self.hold_from = None       # sim time the hold starts
        self.pending = None         # the alert that starts the hold at the next state
        self.last = {}              # step -> command sent for it (re-sent Walls get the same)
        self.sequence = 0
        self.done = False
        self.pub = self.create_publisher(WallCommand, "wall_command", RELIABLE)
        self.create_subscription(Walls, "walls", self.on_walls, RELIABLE)
        self.create_subscription(Alert, "alerts", self.on_alert, RELIABLE)

    def force_at(self, t):
        """Commanded y force and its rate at sim time t."""
        if self.held_force is not None and t >= self.hold_from:
            return self.held_force, 0.0
        return self.f0 + self.alpha * t, self.alpha

    def on_alert(self, alert):
        if alert.kind != self.hold_kind or self.pending is not None or self.held_force is not None:
            return
        self.pending = alert
        self.get_logger().info(f"{alert.kind} alert at t = {alert.time:.4f}: {alert.message}")

    def on_walls(self, w):
        if w.time < 0:
            return              # preparation: the simulator's own forces
        if self.f0 == 0.0:
            self.f0 = 0.5 * (w.applied_force[2] + w.applied_force[3])
        if w.step not in self.last:
            if self.pending is not None:
                # Hold from this state on at the force it has reached: no jump.
                self.held_force, self.hold_from = self.force_at(w.time)[0], w.time
                self.pending = None
                self.get_logger().info(
                    f"holding the y walls at f = {self.held_force:.6f} from t = {w.time:.4f}")
            force, rate = self.force_at(w.time)
            self.sequence += 1
            cmd = WallCommand()
            cmd.stamp = self.get_clock().now().to_msg()
            cmd.sequence = self.sequence
            cmd.valid_from = w.time
            cmd.wall = Y_WALLS
            cmd.force = [force, force]
            cmd.force_rate = [rate, rate]
            self.last = {w.step: cmd}
        self.pub.publish(self.last[w.step])
        if self.hold_for > 0 and self.hold_from is not None and w.time >= self.hold_from + self.hold_for:
            self.get_logger().info(f"held for {self.hold_for}; done at t = {w.time:.4f}")
            self.done = True


def main():
    rclpy.init(args=sys.argv)
    node = HoldAtPrecursor()
    try:
        while rclpy.ok() and not node.done:
            rclpy.spin_once(node, timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
