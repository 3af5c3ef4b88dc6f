#!/usr/bin/env bash
# Runs the Python (rclpy) tests: prepares .venv-ros and msgs_ws with
# scripts/setup_ros.sh (fast when up to date), builds the nodes, sources
# the environment, runs pytest.
# Usage: tests/python/run.sh [pytest args...]
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
bash "$ROOT/scripts/setup_ros.sh"
# The one build run.sh and the `binaries` fixture use, done up front: then no
# test's time limit includes compiling (minutes with LTO on two cores).
(cd "$ROOT" && cargo build --release --workspace --bins)
set +u
# shellcheck disable=SC1091
. "$ROOT/.venv-ros/bin/activate"
# shellcheck disable=SC1091
. "$ROOT/msgs_ws/install/setup.bash"
set -u
cd "$ROOT"
exec python -m pytest -p no:cacheprovider "$ROOT/tests/python" "$@"
