#!/usr/bin/env bash
# The project's test command (README, .ci/run): set-up, format and lint checks, the Rust
# test suites (unit, property, closed-loop, MAVLink over real sockets, API, browser), and the
# pymavlink suite.
#
# Every step runs even when an earlier one failed (only the set-up is fatal); a summary at
# the end lists each step as ok or FAILED with its wall time, and the script exits non-zero
# when any step failed.
#
# Environment:
#   ARDUPILOT_SITL_DIR  the ArduPilot SITL binaries (ardurover, arducopter); when unset, the
#                       directory beside the repository is used if it is there.
#   SKIP_SITL=1         skip everything against real firmware (a quicker local run): the
#                       SITL step, and the pymavlink suite's real-SITL half (no SITL
#                       directory is looked for and ARDUPILOT_SITL_DIR is unset).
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

sitl() {
  # The formation test only; the attitude profile with a motor fault is run by hand
  # (docs/results.md): both fly the same SITL ports.
  cargo test -p tests --test ardupilot_sitl --locked -- --ignored --exact \
    ardupilot_sitl_flies_and_holds_the_formation --nocapture
}

pymavlink() {
  local bin="${CARGO_TARGET_DIR:-$PWD/target}/debug"
  SITL_PLANT_BIN="$bin/sitl-plant" BRIDGE_BIN="$bin/bridge" \
    .venv/bin/python -m pytest -q tests/python
}

# skip NAME WHY: a step not run, listed in the summary.
skip() {
  echo "==> $1: skipped ($2)"
  names+=("$1")
  results+=("skipped")
  times+=(0)
}

step "fmt" cargo fmt --all -- --check
step "clippy" cargo clippy --workspace --all-targets --locked -- -D warnings
step "module cycles" python3 scripts/module-cycles.py \
  bridge/src sitl-plant/src controller/src experiment/src ardupilot/src
# The service for real vehicles only (no sitl-plant, no experiment): type-checked and
# linted; a check shares the clippy step's dependency metadata, a build would compile
# every dependency a second time.
step "bridge without the plant" cargo clippy -p bridge --no-default-features --all-targets \
  --locked -- -D warnings
# Build first so that the Python suite finds the plant and bridge binaries (also when a
# test suite below fails).
step "build" cargo build --workspace --bins --locked
step "cargo test" cargo test --workspace --locked --no-fail-fast -- --test-threads 2

# The formation against real ArduPilot SITL (tests/tests/ardupilot_sitl.rs), whenever the
# binaries are there: ARDUPILOT_SITL_DIR, or the SITL directory beside the repository.
if [ -n "${SKIP_SITL:-}" ]; then
  unset ARDUPILOT_SITL_DIR
elif [ -z "${ARDUPILOT_SITL_DIR:-}" ] && [ -x ../shared/ardupilot-sitl/ardurover ]; then
  ARDUPILOT_SITL_DIR=$(cd ../shared/ardupilot-sitl && pwd)
  export ARDUPILOT_SITL_DIR
fi
if [ -n "${SKIP_SITL:-}" ]; then
  skip "ardupilot sitl" "SKIP_SITL is set"
elif [ -n "${ARDUPILOT_SITL_DIR:-}" ]; then
  step "ardupilot sitl" sitl
else
  skip "ardupilot sitl" "ArduPilot SITL not found; set ARDUPILOT_SITL_DIR"
fi

step "pymavlink" pymavlink

echo
echo "Summary:"
for i in "${!names[@]}"; do
  printf '  %-26s %-18s %5d s\n' "${names[$i]}" "${results[$i]}" "${times[$i]}"
done
if [ "$failed" -ne 0 ]; then
  echo "Some steps FAILED."
  exit 1
fi
echo "All steps passed."
