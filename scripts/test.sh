#!/usr/bin/env bash
# All tests of the testbed, Rust and Python. Usage: scripts/test.sh
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --workspace --release
# rclpy tests against the real nodes (sets up .venv-ros and msgs_ws first).
bash tests/python/run.sh
# Cross-code check against LAMMPS from the same packing (exits non-zero on
# disagreement; installs Debian's lammps when missing).
.venv-ros/bin/python scripts/crosscheck.py
# The same in 3D (spheres, six walls; N = 200, ~40 s to prepare the packing,
# ~20 s for the check on this machine).
.venv-ros/bin/python scripts/crosscheck.py --dim 3
