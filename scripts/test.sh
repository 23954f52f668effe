#!/usr/bin/env bash
# The project's test command (README, .ci/run): set-up, format and lint checks, the Rust
# test suites (unit, property, closed-loop, MAVLink over real sockets, API, browser), and the
# pymavlink suite.
set -euo pipefail
cd "$(dirname "$0")/.."

scripts/setup.sh

cargo fmt --all -- --check
cargo clippy --workspace --all-targets --locked -- -D warnings

# Build first so that the Python suite finds the plant and bridge binaries.
cargo build --workspace --bins --locked
cargo test --workspace --locked -- --test-threads 2

# The formation against real ArduPilot SITL (tests/tests/ardupilot_sitl.rs), whenever the
# binaries are there: ARDUPILOT_SITL_DIR, or the SITL directory beside the repository.
if [ -z "${ARDUPILOT_SITL_DIR:-}" ] && [ -x ../shared/ardupilot-sitl/ardurover ]; then
  ARDUPILOT_SITL_DIR=$(cd ../shared/ardupilot-sitl && pwd)
  export ARDUPILOT_SITL_DIR
fi
if [ -n "${ARDUPILOT_SITL_DIR:-}" ]; then
  # The formation test only; the attitude profile with a motor fault is run by hand
  # (docs/results.md): both fly the same SITL ports.
  cargo test -p tests --test ardupilot_sitl --locked -- --ignored --exact \
    ardupilot_sitl_flies_and_holds_the_formation --nocapture
else
  echo "ArduPilot SITL not found (set ARDUPILOT_SITL_DIR): the real-firmware test is skipped"
fi

SITL_PLANT_BIN="$PWD/target/debug/sitl-plant" BRIDGE_BIN="$PWD/target/debug/bridge" \
  .venv/bin/python -m pytest -q tests/python
