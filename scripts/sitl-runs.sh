#!/usr/bin/env bash
# Runs the real-firmware formation test (tests/tests/ardupilot_sitl.rs,
# ardupilot_sitl_flies_and_holds_the_formation) N times in a row and prints each run's key
# figures and their spread over the runs (min-max, median): the times to a position, to
# running and to held, the control rate, and per window and view (bridge, referee) the
# followers' RMS and max and the copter's horizontal and altitude RMS.
#
#   ARDUPILOT_SITL_DIR=DIR scripts/sitl-runs.sh N [LOG_DIR]
#
# ARDUPILOT_SITL_DIR must hold ardurover, arducopter, motorboat.parm and copter.parm
# (README, "Real ArduPilot"). The test's own variables pass through, e.g. the tables'
# windows of docs/results.md: ARDUPILOT_SITL_WINDOW_S=120 ARDUPILOT_SITL_LATE_S=180 (about
# 9 min a run; the default 60-s window about 4 min). Each run's full output is kept in
# LOG_DIR (default out/sitl-runs), run-K.log. The runs use SITL instances 10-14 (TCP 15760 +
# 10 i): do not start two of these at once. Exits non-zero if any run failed (its figures
# are still printed, as far as it got).
set -uo pipefail
cd "$(dirname "$0")/.."

n=${1:-}
if ! [[ "$n" =~ ^[1-9][0-9]*$ ]]; then
  echo "usage: ARDUPILOT_SITL_DIR=DIR $0 N [LOG_DIR]" >&2
  exit 2
fi
logs=${2:-out/sitl-runs}
dir=${ARDUPILOT_SITL_DIR:-}
for f in ardurover arducopter motorboat.parm copter.parm; do
  if [ -z "$dir" ] || [ ! -e "$dir/$f" ]; then
    echo "ARDUPILOT SITL NOT FOUND: ARDUPILOT_SITL_DIR='${dir}' has no $f." >&2
    echo "Point ARDUPILOT_SITL_DIR at a directory holding ardurover, arducopter," >&2
    echo "motorboat.parm and copter.parm (README, \"Real ArduPilot\": how to build them)." >&2
    exit 2
  fi
done
mkdir -p "$logs"

cargo build -p tests --tests --locked || exit 1
echo "windows: ARDUPILOT_SITL_WINDOW_S=${ARDUPILOT_SITL_WINDOW_S:-60 (default)}" \
  "ARDUPILOT_SITL_LATE_S=${ARDUPILOT_SITL_LATE_S:-0 (default)}"
failed=0
for k in $(seq 1 "$n"); do
  log="$logs/run-$k.log"
  echo "==> run $k of $n ($(date -u +%H:%M:%S) UTC) -> $log"
  t0=$SECONDS
  cargo test -p tests --test ardupilot_sitl --locked -- --ignored --exact \
    ardupilot_sitl_flies_and_holds_the_formation --nocapture >"$log" 2>&1
  rc=$?
  echo "wall $((SECONDS - t0)) s, exit $rc" >>"$log"
  if [ "$rc" -ne 0 ]; then
    failed=1
    echo "==> run $k FAILED (exit $rc); the end of its log:" >&2
    tail -n 20 "$log" >&2
  fi
done

python3 - "$n" "$logs" <<'EOF'
import re, statistics, sys

n, logs = int(sys.argv[1]), sys.argv[2]
runs = []
for k in range(1, n + 1):
    text = open(f"{logs}/run-{k}.log", errors="replace").read()
    r = {}
    def grab(key, pattern):
        m = re.search(pattern, text)
        if m:
            r[key] = float(m.group(1))
    grab("positions after SITL start (s)", r"positions after ([\d.]+) s")
    grab("running after Start (s)", r"running ([\d.]+) s after start")
    grab("held after Start (s)", r"held from ([\d.]+) s after start")
    grab("control rate (Hz)", r"control rate ([\d.]+) Hz")
    grab("wall (s)", r"wall (\d+) s, exit")
    for m in re.finditer(
        r"(window [AB])[^(\n]*\((bridge|referee), \d+ samples\): followers RMS/max \[([^\]]*)\] m; "
        r"copter horizontal RMS ([\d.]+) \(max ([\d.]+)\) m, altitude RMS ([\d.]+)", text):
        w, who = m.group(1), m.group(2)
        pairs = re.findall(r"\(([\d.]+), ([\d.]+)\)", m.group(3))
        for i, (rms, mx) in enumerate(pairs):
            r[f"{w} {who} boat {i + 2} RMS (m)"] = float(rms)
            r[f"{w} {who} boat {i + 2} max (m)"] = float(mx)
        r[f"{w} {who} copter horizontal RMS (m)"] = float(m.group(4))
        r[f"{w} {who} copter horizontal max (m)"] = float(m.group(5))
        r[f"{w} {who} copter altitude RMS (m)"] = float(m.group(6))
    r["passed"] = "test result: ok" in text
    runs.append(r)

keys = []
for r in runs:
    keys += [k for k in r if k not in keys and k != "passed"]
print()
print(f"{n} runs; passed: {sum(r['passed'] for r in runs)} of {n}")
print(f"{'figure':44} " + " ".join(f"{'run ' + str(k + 1):>8}" for k in range(n))
      + f" {'min':>8} {'median':>8} {'max':>8}")
for key in keys:
    xs = [r.get(key) for r in runs]
    got = [x for x in xs if x is not None]
    cells = " ".join(f"{x:8.3f}" if x is not None else f"{'-':>8}" for x in xs)
    spread = (f" {min(got):8.3f} {statistics.median(got):8.3f} {max(got):8.3f}"
              if got else "")
    print(f"{key:44} {cells}{spread}")
EOF
exit "$failed"
