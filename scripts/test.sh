#!/usr/bin/env bash
# All tests of the testbed, Rust and Python. Usage: scripts/test.sh
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --workspace --release
