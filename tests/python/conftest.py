"""Shared fixtures for the Python (rclpy) tests of the testbed.

Run through tests/python/run.sh, which prepares .venv-ros and msgs_ws (via
scripts/setup_ros.sh) and sources them; running pytest by hand needs

    . .venv-ros/bin/activate && . msgs_ws/install/setup.bash
    python -m pytest tests/python

Fixtures:
  domain_id       a ROS_DOMAIN_ID no other test on this machine holds (flock)
  ros             an rclpy context + executor on that domain, shut down after
  processes       starts processes; ends each one (by its pid) after the test
  binaries        builds every binary of the workspace (release), returns name -> path
  cargo_example   builds a Rust example of a workspace crate, returns its path
"""

import fcntl
import json
import os
import queue
import random
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

# Fast DDS keeps the OS default UDP receive buffer (~208 KB) unless told
# otherwise, and RustDDS sends large samples as bursts of ~64 KB datagrams:
# without this, samples of a few hundred KB are silently lost (see
# shared/ros2-python.md). Must be set before the first rclpy context exists.
os.environ.setdefault("FASTDDS_BUILTIN_TRANSPORTS", "DEFAULT?sockets_size=4194304")

try:
    import rclpy  # noqa: E402
    from rclpy.executors import SingleThreadedExecutor  # noqa: E402
    import granular_msgs.msg  # noqa: E402,F401
except ImportError as e:  # pragma: no cover - environment problem, not a test result
    raise pytest.UsageError(
        f"cannot import rclpy / granular_msgs ({e}). Run tests/python/run.sh, or "
        "scripts/setup_ros.sh and then: . .venv-ros/bin/activate && "
        ". msgs_ws/install/setup.bash"
    ) from e


# ---------------------------------------------------------------- domain ids
_LOCK_DIR = Path(os.environ.get("GRANULAR_DOMAIN_LOCK_DIR", "/tmp/granular-ros-domains"))


@pytest.fixture
def domain_id():
    """A ROS_DOMAIN_ID in 1..101 held exclusively (flock) for this test.

    The lock is an flock on /tmp/granular-ros-domains/<id>.lock, so it is
    released even if the test process dies; other test suites on the machine
    can use the same scheme to avoid hearing each other.
    """
    _LOCK_DIR.mkdir(parents=True, exist_ok=True)
    candidates = list(range(1, 102))
    random.shuffle(candidates)
    for d in candidates:
        f = open(_LOCK_DIR / f"{d}.lock", "w")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        try:
            yield d
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)
            f.close()
        return
    pytest.fail("no free ROS_DOMAIN_ID in 1..101")


# ---------------------------------------------------------------- rclpy
class Ros:
    """An rclpy context on one domain, with an executor and spin helpers."""

    def __init__(self, domain: int):
        self.domain = domain
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.nodes = []

    def node(self, name: str, **kwargs):
        n = rclpy.create_node(name, context=self.context, **kwargs)
        self.nodes.append(n)
        self.executor.add_node(n)
        return n

    def spin_until(self, cond, timeout: float, what: str = "condition"):
        """Spins until cond() is true; fails the test after timeout seconds."""
        deadline = time.monotonic() + timeout
        while not cond():
            if time.monotonic() > deadline:
                pytest.fail(f"timed out after {timeout} s waiting for {what}")
            self.executor.spin_once(timeout_sec=0.02)

    def close(self):
        for n in self.nodes:
            self.executor.remove_node(n)
            n.destroy_node()
        self.executor.shutdown()
        rclpy.shutdown(context=self.context)


@pytest.fixture
def ros(domain_id):
    r = Ros(domain_id)
    try:
        yield r
    finally:
        r.close()


# ---------------------------------------------------------------- processes
class Proc:
    """A started process whose stdout lines are collected by a thread."""

    def __init__(self, args, env):
        self.args = args
        self.popen = subprocess.Popen(
            args,
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.lines: "queue.Queue[str]" = queue.Queue()
        self.stderr_tail: list = []
        threading.Thread(target=self._pump, args=(self.popen.stdout, True), daemon=True).start()
        threading.Thread(target=self._pump, args=(self.popen.stderr, False), daemon=True).start()

    def _pump(self, stream, is_stdout):
        for line in stream:
            if is_stdout:
                self.lines.put(line.rstrip("\n"))
            else:
                self.stderr_tail = (self.stderr_tail + [line])[-50:]

    def json_event(self, event: str, timeout: float, spin=None):
        """Waits for a JSON line {"event": event, ...} on stdout (spinning `spin`)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=0.02)
            except queue.Empty:
                if self.popen.poll() is not None:
                    pytest.fail(
                        f"{self.args[0]} exited with {self.popen.returncode}:\n"
                        + "".join(self.stderr_tail)
                    )
                if spin is not None:
                    spin()
                continue
            try:
                obj = json.loads(line)
            except ValueError:
                continue
            if obj.get("event") == event:
                return obj
            if obj.get("event") == "timeout":
                pytest.fail(f"{self.args[0]} reported {obj}")
        pytest.fail(f"no '{event}' event from {self.args[0]} within {timeout} s")

    def stop(self):
        if self.popen.poll() is None:
            self.popen.terminate()
            try:
                self.popen.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait(timeout=5)


@pytest.fixture
def processes():
    """processes.start(args, env) -> Proc; every one is ended after the test."""
    started = []

    class Launcher:
        def start(self, args, env=None):
            p = Proc([str(a) for a in args], env if env is not None else dict(os.environ))
            started.append(p)
            return p

    try:
        yield Launcher()
    finally:
        for p in started:
            p.stop()


# ---------------------------------------------------------------- cargo
_built: dict = {}


def build_cargo_example(package: str, example: str) -> Path:
    """`cargo build --release --example` and the path of the executable.

    Honours CARGO_TARGET_DIR (cargo reports the artifact path itself).
    """
    key = (package, example)
    if key in _built:
        return _built[key]
    cmd = [
        "cargo", "build", "--release", "--quiet", "-p", package, "--example", example,
        "--message-format=json-render-diagnostics",
    ]
    res = subprocess.run(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=sys.stderr, text=True)
    if res.returncode != 0:
        pytest.fail(f"{' '.join(cmd)} failed with {res.returncode}")
    exe = None
    for line in res.stdout.splitlines():
        try:
            m = json.loads(line)
        except ValueError:
            continue
        if m.get("reason") == "compiler-artifact" and m.get("executable") and \
                m.get("target", {}).get("name") == example:
            exe = Path(m["executable"])
    if exe is None or not exe.exists():
        pytest.fail(f"cargo did not report an executable for example {example}")
    _built[key] = exe
    return exe


@pytest.fixture(scope="session")
def cargo_example():
    return build_cargo_example


@pytest.fixture(scope="session")
def binaries():
    """`cargo build --release --workspace --bins`, as scripts/run.sh builds:
    one feature set for all (cargo unifies features per command, so builds of
    other package sets would compile the nodes again). name -> path."""
    cmd = ["cargo", "build", "--release", "--quiet", "--workspace", "--bins",
           "--message-format=json-render-diagnostics"]
    res = subprocess.run(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=sys.stderr, text=True)
    if res.returncode != 0:
        pytest.fail(f"{' '.join(cmd)} failed with {res.returncode}")
    exes = {}
    for line in res.stdout.splitlines():
        try:
            m = json.loads(line)
        except ValueError:
            continue
        if m.get("reason") == "compiler-artifact" and m.get("executable"):
            exes[m["target"]["name"]] = Path(m["executable"])
    assert {"simulator", "loader", "analyzer", "dem"} <= exes.keys(), exes
    return exes


# ---------------------------------------------------------------- run.sh
def run_sh(ros, config, out, ns, *params, timeout, linger=2.0, until=None):
    """Runs `scripts/run.sh CONFIG --out OUT --ns NS --margin 2 --timeout T
    PARAMS...` on the `ros` fixture's domain, spinning its executor meanwhile,
    then `linger` seconds more (or until `until()`) for the last samples.
    run.sh overrunning by a minute is ended with SIGTERM (it stops its nodes).
    Returns (returncode, output); the output's tail goes to stderr."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros.domain))
    cmd = ["bash", str(REPO / "scripts/run.sh"), config, "--out", str(out), "--ns", ns,
           "--margin", "2", "--timeout", str(timeout), *params]
    proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    output = []
    threading.Thread(target=lambda: output.extend(proc.stdout), daemon=True).start()
    try:
        ros.spin_until(lambda: proc.poll() is not None, timeout + 60, "run.sh to finish")
        deadline = time.monotonic() + linger
        while time.monotonic() < deadline and not (until is not None and until()):
            ros.executor.spin_once(timeout_sec=0.05)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=5)
    text = "".join(output)
    sys.stderr.write(text[-4000:])
    return proc.returncode, text
