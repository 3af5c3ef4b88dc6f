#!/usr/bin/env python3
"""Snapshot size and Rust-to-rclpy delivery through the real simulator.

For each N (default 1024 and 16384) the simulator is started from a prepared
packing (packing_file; packings cached in out/bench as scripts/bench.sh makes
them: a 256-grain `dem prepare`, tiled k x k by scripts/lammps/tile_packing.py)
and driven by the Rust loader in lockstep, as scripts/run.sh runs it, twice
for --seconds of wall time each:
  1. snapshot_period = 0 (no snapshots): the reference steps/s;
  2. snapshots every --snapshot-period (capped at --max-rate-hz).
An rclpy probe takes the serialized ParticleStates and Contacts (raw, so their
size on the wire is known), decodes them, and measures the latency from the
stamp (the simulator's publication time, same machine clock) to arrival.

Prints, per N: bytes per sample, snapshots published (the simulator's closing
log line) and received whole (both messages of a step), latency median / p90 /
max, arrival rate, and the simulator's overall steps/s with and without
snapshots and their ratio: a ratio near 1 means DDS does not throttle the
simulation. Figures only, no pass/fail (machines are shared and noisy).

Usage: .venv-ros/bin/python scripts/snapshot_delivery.py [--sizes 1024 16384]
       [--seconds 40] [--snapshot-period P] [--max-rate-hz 2] [--control-period C]
(sourcing msgs_ws/install/setup.bash first, or run through scripts/run.sh's venv).
"""

import argparse
import os
import re
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

# Before rclpy: Fast DDS's default UDP receive buffer drops ~1 MB samples (README).
os.environ.setdefault("FASTDDS_BUILTIN_TRANSPORTS", "DEFAULT?sockets_size=4194304")

import rclpy  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402

from granular_msgs.msg import Contacts, ParticleStates  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "out" / "bench"
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target")) / "release"
BEST_EFFORT = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT,
                         history=HistoryPolicy.KEEP_LAST)
DONE = re.compile(r"done: t = (\S+), (\d+) loading steps in (\S+) s \((\S+) steps/s computing, "
                  r"(\S+) steps/s overall\).*; (\d+) snapshots")


def packing(n):
    """out/bench/packing_n{n}.json, made as scripts/bench.sh makes it."""
    path = BENCH / f"packing_n{n}.json"
    if path.exists():
        return path
    BENCH.mkdir(parents=True, exist_ok=True)
    base = BENCH / "packing_n256.json"
    if not base.exists():
        print("preparing N = 256 (dem prepare, full protocol; a few minutes) ...", flush=True)
        tmp = base.with_suffix(".tmp")
        subprocess.run([TARGET / "dem", "prepare", "--n", "256", "--seed", "1", "--out", tmp],
                       check=True, stdout=subprocess.DEVNULL)
        tmp.rename(base)
    k = round((n / 256) ** 0.5)
    if k * k * 256 != n:
        sys.exit(f"N = {n} is not 256 k^2")
    subprocess.run([sys.executable, ROOT / "scripts/lammps/tile_packing.py", base, str(k), path],
                   check=True)
    return path


def run(n, seconds, snapshot_period, max_rate, control_period, domain):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    common = ["--ros-args", "-r", "__ns:=/delivery"]
    sim = subprocess.Popen(
        [TARGET / "simulator", *common, "-p", f"packing_file:={packing(n)}",
         "-p", f"snapshot_period:={snapshot_period}", "-p", f"snapshot_max_rate_hz:={max_rate}",
         "-p", f"control_period:={control_period}", "-p", "threads:=2"],
        env=env, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    loader = subprocess.Popen([TARGET / "loader", *common], env=env,
                              stderr=subprocess.DEVNULL, stdout=subprocess.DEVNULL)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node("delivery_probe", context=ctx)
    got = {"particles": {}, "contacts": {}}
    sizes = {"particles": [], "contacts": []}
    latency = []

    def on(kind, typ):
        def cb(raw):
            now = time.time()
            m = deserialize_message(raw, typ)
            sizes[kind].append(len(raw))
            got[kind][m.step] = now
            latency.append(now - (m.stamp.sec + 1e-9 * m.stamp.nanosec))
        return cb

    node.create_subscription(ParticleStates, "/delivery/particles", on("particles", ParticleStates),
                             BEST_EFFORT, raw=True)
    node.create_subscription(Contacts, "/delivery/contacts", on("contacts", Contacts),
                             BEST_EFFORT, raw=True)
    ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds and sim.poll() is None:
        ex.spin_once(timeout_sec=0.05)
    sim.send_signal(signal.SIGINT)
    end = time.monotonic() + 5
    while time.monotonic() < end:          # samples still in flight
        ex.spin_once(timeout_sec=0.05)
    _, err = sim.communicate(timeout=300)   # it stops at the end of a control period
    loader.send_signal(signal.SIGINT)
    loader.wait(timeout=10)
    ex.shutdown()
    node.destroy_node()
    rclpy.shutdown(context=ctx)
    m = DONE.search(err)
    if m is None:
        sys.exit(f"N = {n}: no closing line from the simulator:\n{err[-2000:]}")
    whole = sorted(set(got["particles"]) & set(got["contacts"]))
    arrivals = sorted(max(got["particles"][s], got["contacts"][s]) for s in whole)
    rate = (len(arrivals) - 1) / (arrivals[-1] - arrivals[0]) if len(arrivals) > 1 else None
    return {
        "steps_per_s": float(m.group(5)), "steps": int(m.group(2)), "published": int(m.group(6)),
        "whole": len(whole), "bytes_particles": max(sizes["particles"], default=None),
        "bytes_contacts": max(sizes["contacts"], default=None), "latency": sorted(latency),
        "rate_hz": rate,
    }


def ms(x):
    return f"{1e3 * x:.1f}"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1024, 16384])
    ap.add_argument("--seconds", type=float, default=40.0, help="wall time per run")
    ap.add_argument("--snapshot-period", type=float, default=None,
                    help="sim time between snapshots (default: the N's config file value)")
    ap.add_argument("--max-rate-hz", type=float, default=2.0)
    ap.add_argument("--control-period", type=float, default=None,
                    help="sim time per lockstep cycle (default: 0.1 for N <= 1024, 0.001 above)")
    ap.add_argument("--domain", type=int, default=77)
    a = ap.parse_args()
    print(f"cores {os.cpu_count()}, load average {os.getloadavg()[0]:.2f} at start")
    print("| N | ParticleStates B | Contacts B | snapshots published | received whole | "
          "latency median / p90 / max ms | arrival rate Hz | steps/s without | with | ratio |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for n in a.sizes:
        cp = a.control_period or (0.1 if n <= 1024 else 0.001)
        sp = a.snapshot_period or (0.5 if n <= 1024 else 0.002)
        ref = run(n, a.seconds, 0.0, a.max_rate_hz, cp, a.domain)
        r = run(n, a.seconds, sp, a.max_rate_hz, cp, a.domain)
        lat = r["latency"]
        lat_s = (f"{ms(statistics.median(lat))} / {ms(lat[int(0.9 * (len(lat) - 1))])} / {ms(lat[-1])}"
                 if lat else "-")
        rate = f"{r['rate_hz']:.2f}" if r["rate_hz"] else "-"
        print(f"| {n} | {r['bytes_particles']} | {r['bytes_contacts']} | {r['published']} | "
              f"{r['whole']} | {lat_s} | {rate} | {ref['steps_per_s']:.0f} | "
              f"{r['steps_per_s']:.0f} | {r['steps_per_s'] / ref['steps_per_s']:.2f} |", flush=True)
        print(f"  (N = {n}: snapshot_period {sp} T, max rate {a.max_rate_hz} Hz, control period {cp} T,"
              f" {r['steps']} steps with snapshots, {ref['steps']} without)", flush=True)


if __name__ == "__main__":
    main()
