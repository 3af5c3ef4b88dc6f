"""An rclpy probe for test_netns.py, run inside a network namespace.

Spins for --seconds on --domain and prints one JSON line: the nodes it
discovered, the topics, and the Walls and Alerts it received from /netns.
"""

import argparse
import json
import os
import time

os.environ.setdefault("FASTDDS_BUILTIN_TRANSPORTS", "DEFAULT?sockets_size=4194304")

import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402

from granular_msgs.msg import Alert, Walls  # noqa: E402

ap = argparse.ArgumentParser()
ap.add_argument("--domain", type=int, required=True)
ap.add_argument("--seconds", type=float, required=True)
a = ap.parse_args()
ctx = rclpy.Context()
rclpy.init(context=ctx, domain_id=a.domain)
node = rclpy.create_node("netns_probe", context=ctx)
walls, alerts = [], []
node.create_subscription(Walls, "/netns/walls", lambda m: walls.append(m.time),
                         QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
node.create_subscription(Alert, "/netns/alerts", lambda m: alerts.append(m.kind),
                         QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                                    durability=DurabilityPolicy.TRANSIENT_LOCAL))
ex = SingleThreadedExecutor(context=ctx)
ex.add_node(node)
nodes = set()
end = time.monotonic() + a.seconds
while time.monotonic() < end:
    ex.spin_once(timeout_sec=0.05)
    nodes |= {f"{ns.rstrip('/')}/{n}" for n, ns in node.get_node_names_and_namespaces()}
topics = sorted(t for t, _ in node.get_topic_names_and_types())
print(json.dumps({"nodes": sorted(nodes), "topics": topics, "walls": len(walls),
                  "last_wall_time": max(walls, default=None), "alerts": alerts}), flush=True)
ex.shutdown()
node.destroy_node()
rclpy.shutdown(context=ctx)
