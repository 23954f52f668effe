#!/usr/bin/env bash
# The project's test command (README, .ci/run): set-up, format and lint checks, the Rust
# test suites (unit, property, closed-loop, MAVLink over real sockets, API, browser), and the
# pymavlink suite with the fleet's Python client on a Zenoh router.
#
# Every step runs even when an earlier one failed (only the set-up is fatal); a summary at
# the end lists each step as ok, FAILED or NOT RUN with its wall time, and the script exits
# non-zero when any step failed or could not run.
#
# Environment:
#   ARDUPILOT_SITL_DIR  the ArduPilot SITL directory: ardurover, arducopter, motorboat.parm
#                       and copter.parm (README, "Real ArduPilot": how to get them). Nothing
#                       else is looked for. Without it the real-firmware steps (the Rust
#                       formation test and the pymavlink suite's real-SITL half) are NOT RUN,
#                       listed so in the summary, and the script exits non-zero.
#   SKIP_SITL=1         leave the real-firmware steps out on purpose (a quicker local run):
#                       they are listed as NOT RUN (SKIP_SITL=1) and do not fail the run.
#   CARGO_TARGET_DIR    honoured as by cargo (the pymavlink suite runs the binaries there).
set -uo pipefail
cd "$(dirname "$0")/.."

scripts/setup.sh || { echo "scripts/setup.sh failed" >&2; exit 1; }

names=()
results=()
times=()
failed=0

# step NAME COMMAND...: runs the command, records its exit status and wall time.
step() {
  local name=$1
  shift
  echo "==> $name"
  local t0=$SECONDS
  "$@"
  local rc=$?
  names+=("$name")
  times+=($((SECONDS - t0)))
  if [ "$rc" -eq 0 ]; then
    results+=("ok")
  else
    results+=("FAILED (exit $rc)")
    failed=1
    echo "==> $name: FAILED (exit $rc)" >&2
  fi
}

# The field envelope's two rigs (tests/tests/ardupilot_envelope.rs: SITL instances and ports of
# their own) fly for about seven minutes: they start first, in the background, and the
# circle's formation test and the Python suites run beside them (each on SITL instances or
# plant ports of its own; the rigs leave most of the two cores idle). `sitl_envelope` waits
# for them and prints their output.
envelope_pid=""
envelope_log="${CARGO_TARGET_DIR:-$PWD/target}/ardupilot-envelope.log"

sitl_start_envelope() {
  cargo test -p tests --test ardupilot_sitl --test ardupilot_envelope --locked --no-run || return 1
  cargo test -p tests --test ardupilot_envelope --locked -- --ignored --test-threads 2 \
    --nocapture >"$envelope_log" 2>&1 &
  envelope_pid=$!
}

# The circle's formation test (the attitude profile with a motor fault is run by hand,
# docs/results.md: both fly the same SITL ports).
sitl_circle() {
  sitl_start_envelope || return 1
  cargo test -p tests --test ardupilot_sitl --locked -- --ignored --exact \
    ardupilot_sitl_flies_and_holds_the_formation --nocapture
}

sitl_envelope() {
  if [ -z "$envelope_pid" ]; then
    echo "the field envelope's rigs did not start (see the circle's step)" >&2
    return 1
  fi
  wait "$envelope_pid"
  local rc=$?
  cat "$envelope_log"
  return "$rc"
}

# The Rust suites (cargo-nextest, .config/nextest.toml), then the doc tests, which nextest
# does not run.
rust_tests() {
  local rc=0
  cargo nextest run --workspace --locked --no-fail-fast || rc=1
  cargo test --workspace --doc --locked || rc=1
  return "$rc"
}

# pymavlink [PYTEST ARGS...]: the pymavlink suite against the debug binaries.
pymavlink() {
  local bin="${CARGO_TARGET_DIR:-$PWD/target}/debug"
  SITL_PLANT_BIN="$bin/sitl-plant" BRIDGE_BIN="$bin/bridge" \
    .venv/bin/python -m pytest -q -rs "$@"
}

not_run=()

# not_run NAME WHY: a step that could not run, listed loudly in the summary; it fails the
# run unless the user opted out (SKIP_SITL=1).
not_run() {
  echo "==> $1: NOT RUN ($2)" >&2
  names+=("$1")
  times+=(0)
  if [ "${SKIP_SITL:-}" = "1" ]; then
    results+=("NOT RUN (SKIP_SITL=1)")
  else
    results+=("NOT RUN")
    not_run+=("$1: $2")
  fi
}

# Why the real-firmware steps cannot run, if they cannot (empty when they can).
sitl_missing() {
  if [ "${SKIP_SITL:-}" = "1" ]; then
    echo "SKIP_SITL=1"
    return
  fi
  if [ -z "${ARDUPILOT_SITL_DIR:-}" ]; then
    echo "ARDUPILOT_SITL_DIR is not set"
    return
  fi
  local f
  for f in ardurover arducopter motorboat.parm copter.parm; do
    if [ ! -e "$ARDUPILOT_SITL_DIR/$f" ]; then
      echo "ARDUPILOT_SITL_DIR=$ARDUPILOT_SITL_DIR has no $f"
      return
    fi
  done
}

step "fmt" cargo fmt --all -- --check
step "clippy" cargo clippy --workspace --all-targets --locked -- -D warnings
step "module cycles" python3 scripts/module-cycles.py \
  bridge/src sitl-plant/src controller/src experiment/src ardupilot/src
# The service for real vehicles only (no sitl-plant, no experiment): linted (every target,
# the binary among them) and its unit tests built and run (it compiles the bridge and its
# dependencies a second time, without the plant's features).
step "bridge without the plant: clippy" cargo clippy -p bridge --no-default-features \
  --all-targets --locked -- -D warnings
step "bridge without the plant: unit tests" cargo test -p bridge --no-default-features \
  --lib --locked
# Build first so that the Python suite finds the plant and bridge binaries (also when a
# test suite below fails).
step "build" cargo build --workspace --bins --locked
step "cargo test (nextest, doc tests)" rust_tests

# Against real ArduPilot SITL (tests/tests/ardupilot_sitl.rs, tests/tests/ardupilot_envelope.rs
# and the pymavlink suite's real-SITL half): only from ARDUPILOT_SITL_DIR.
why=$(sitl_missing)
if [ "${SKIP_SITL:-}" = "1" ]; then
  # The pymavlink suite skips its real-SITL half without the variable.
  unset ARDUPILOT_SITL_DIR
elif [ -n "$why" ]; then
  unset ARDUPILOT_SITL_DIR
else
  ARDUPILOT_SITL_DIR=$(cd "$ARDUPILOT_SITL_DIR" && pwd)
  export ARDUPILOT_SITL_DIR
fi
if [ -n "$why" ]; then
  not_run "ardupilot sitl: circle" "$why"
else
  step "ardupilot sitl: circle" sitl_circle
fi

# The pymavlink suite against the plant and the bridge, then its real-SITL half (the
# conformance checks of tests/python/test_conformance.py against the firmware).
step "pymavlink" pymavlink tests/python -k "not ardupilot" --ignore=tests/python/test_fleet.py
# Three formations on one Zenoh router: the user's script (examples/fleet_client.py) and
# `bridge fleet` against three bridges, each with its own built-in plant.
step "fleet: Python client, three bridges" pymavlink tests/python/test_fleet.py
if [ -n "$why" ]; then
  not_run "pymavlink real-SITL half" "$why"
  not_run "ardupilot sitl: field envelope" "$why"
else
  step "pymavlink real-SITL half" pymavlink tests/python/test_conformance.py -k ardupilot
  step "ardupilot sitl: field envelope" sitl_envelope
fi

echo
echo "Summary:"
for i in "${!names[@]}"; do
  printf '  %-38s %-22s %5d s\n' "${names[$i]}" "${results[$i]}" "${times[$i]}"
done
if [ "${#not_run[@]}" -gt 0 ]; then
  echo
  echo "!!! NOT RUN: the steps against real ArduPilot SITL did not run:"
  for r in "${not_run[@]}"; do
    echo "!!!   $r"
  done
  echo "!!! Point ARDUPILOT_SITL_DIR at a directory holding ardurover, arducopter,"
  echo "!!! motorboat.parm and copter.parm (README, \"Real ArduPilot\": how to build them),"
  echo "!!! or leave them out on purpose with SKIP_SITL=1."
fi
if [ "${SKIP_SITL:-}" = "1" ]; then
  echo
  echo "!!! NOT RUN (SKIP_SITL=1): the formation test against real ArduPilot SITL and the"
  echo "!!! pymavlink suite's real-SITL half were left out on request."
fi
if [ "$failed" -ne 0 ]; then
  echo "Some steps FAILED."
  exit 1
fi
if [ "${#not_run[@]}" -gt 0 ]; then
  echo "Some steps were NOT RUN."
  exit 1
fi
echo "All steps passed."
