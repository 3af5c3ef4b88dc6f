#!/usr/bin/env bash
# Runs the Python (rclpy) tests: prepares .venv-ros and msgs_ws with
# scripts/setup_ros.sh (fast when up to date), sources them, runs pytest.
# Usage: tests/python/run.sh [pytest args...]
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
bash "$ROOT/scripts/setup_ros.sh"
set +u
# shellcheck disable=SC1091
. "$ROOT/.venv-ros/bin/activate"
# shellcheck disable=SC1091
. "$ROOT/msgs_ws/install/setup.bash"
set -u
cd "$ROOT"
exec python -m pytest -p no:cacheprovider "$ROOT/tests/python" "$@"
