#!/usr/bin/env python3
"""Checkpoint a long run: every PERIOD seconds of wall time, ask the
simulator's ~/save_state service (granular_msgs/srv/SaveState) to save its
full state, keeping the newest KEEP files. A run that dies (machine, session)
is continued with `-p resume_file:=FILE`, bit for bit in lockstep.

Usage (in the run's ROS_DOMAIN_ID, after sourcing msgs_ws, see README):
    checkpoint.py --service /run_123/simulator/save_state --dir DIR
                  [--period 600] [--keep 2]

Files are DIR/state_<step>.bin; each response is printed as one JSON line.
Stops on SIGINT/SIGTERM, or when the service has been gone for --gone s.
"""
import argparse
import json
import signal
import sys
import time
from pathlib import Path

import rclpy
from granular_msgs.srv import SaveState


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--service", default="/simulator/save_state")
    ap.add_argument("--dir", type=Path, required=True)
    ap.add_argument("--period", type=float, default=600.0, help="wall seconds between saves")
    ap.add_argument("--keep", type=int, default=2, help="newest files kept")
    ap.add_argument("--gone", type=float, default=120.0,
                    help="stop when the service was unavailable this long (s)")
    a = ap.parse_args()
    a.dir.mkdir(parents=True, exist_ok=True)
    rclpy.init()
    node = rclpy.create_node("checkpoint")
    client = node.create_client(SaveState, a.service)
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.append(1))
    saved: list[Path] = []
    seen = time.monotonic()
    next_save = time.monotonic()
    while not stop:
        rclpy.spin_once(node, timeout_sec=0.5)
        now = time.monotonic()
        if client.service_is_ready():
            seen = now
        elif now - seen > a.gone:
            print(json.dumps({"event": "service_gone", "service": a.service}), flush=True)
            break
        if now < next_save or not client.service_is_ready():
            continue
        next_save = now + a.period
        # The step is only known from the answer: save to a fixed name, then rename.
        tmp = a.dir / ".saving.bin"
        future = client.call_async(SaveState.Request(path=str(tmp)))
        while not future.done() and not stop:
            rclpy.spin_once(node, timeout_sec=0.5)
        if not future.done():
            break
        r = future.result()
        out = {"event": "saved" if r.success else "refused", "step": r.step, "time": r.time,
               "message": r.message}
        if r.success:
            final = a.dir / f"state_{r.step}.bin"
            tmp.rename(final)
            saved.append(final)
            out["path"] = str(final)
            while len(saved) > a.keep:
                saved.pop(0).unlink(missing_ok=True)
        print(json.dumps(out), flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
