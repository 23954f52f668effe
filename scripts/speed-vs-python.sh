#!/usr/bin/env bash
# The Rust bridge against the Python reference of the paper's Case 1, timed side by side in
# one run on this machine (docs/performance.md, "Against a Python reference, side by side").
#
#   scripts/speed-vs-python.sh              # 5 repetitions of each command, interleaved
#   REPS=9 MC_RUNS=400 scripts/speed-vs-python.sh
#
# Builds the release bridge (cargo does nothing when it is up to date), runs one untimed
# warm-up round, then REPS rounds; each round runs every command once, in this order:
#
#   python       the venv's python scripts/reference/case1.py --quiet (one 30-s run of Case 1)
#   bridge-one   target/release/bridge simulate --scenario paper --case 1 --profile paper
#                --out DIR (the same run; it also writes timeseries.csv and the plots)
#   mc-1thread   RAYON_NUM_THREADS=1 bridge simulate --monte-carlo MC_RUNS --seed 1 --case 1
#                --profile paper --out DIR (metrics only, one core, like the Python)
#   mc-2thread   the same on every core (rayon's default)
#   mc-default   bridge simulate --monte-carlo MC_RUNS --seed 1 --out DIR (the profile and
#                cases of the Monte-Carlo sections: improved, cases 1-3 cycling), every core
#
# Each command is timed by hyperfine (one run per call, no shell) when it is installed,
# else (or with NO_HYPERFINE=1) by this script's own loop (wall clock from time.perf_counter, CPU from the child's
# rusage). It prints, per command, the median and min-max of the wall time and of the CPU
# time (user + system), per process and per 30-s run (a Monte-Carlo process's time over
# MC_RUNS), the load average sampled around every run, and the ratio of the Python's median
# over each other command's median (per 30-s run). Everything goes to
# out/speed-vs-python/<UTC time>/ (results.json, summary.txt).
set -euo pipefail
cd "$(dirname "$0")/.."

REPS="${REPS:-5}"
MC_RUNS="${MC_RUNS:-200}"

if [ -x .venv/bin/python ] && .venv/bin/python -c 'import numpy' 2>/dev/null; then
  PY="$PWD/.venv/bin/python"
elif python3 -c 'import numpy' 2>/dev/null; then
  PY="$(command -v python3)"
else
  echo "numpy not found: run scripts/setup.sh (it installs scripts/reference/requirements.txt into .venv)" >&2
  exit 1
fi

cargo build --release -p bridge --locked
BRIDGE="$PWD/target/release/bridge"

STAMP="$(date -u +%Y%m%dT%H%M%SZ)"
OUT="$PWD/out/speed-vs-python/$STAMP"
mkdir -p "$OUT"
SCRATCH="$(mktemp -d)"
trap 'rm -rf "$SCRATCH"' EXIT

HYPERFINE="$(command -v hyperfine || true)"
[ -z "${NO_HYPERFINE:-}" ] || HYPERFINE=""

exec "$PY" - "$PY" "$BRIDGE" "$REPS" "$MC_RUNS" "$OUT" "$SCRATCH" "$HYPERFINE" <<'EOF'
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from datetime import datetime, timezone

py, bridge, reps, mc_runs, out, scratch, hyperfine = sys.argv[1:8]
reps, mc_runs = int(reps), int(mc_runs)
root = os.getcwd()

commands = [
    ("python", [py, "scripts/reference/case1.py", "--quiet"], {}, 1),
    ("bridge-one", [bridge, "simulate", "--scenario", "paper", "--case", "1", "--profile",
                    "paper", "--out", f"{scratch}/one"], {}, 1),
    ("mc-1thread", [bridge, "simulate", "--monte-carlo", str(mc_runs), "--seed", "1", "--case",
                    "1", "--profile", "paper", "--out", f"{scratch}/mc1"],
     {"RAYON_NUM_THREADS": "1"}, mc_runs),
    ("mc-2thread", [bridge, "simulate", "--monte-carlo", str(mc_runs), "--seed", "1", "--case",
                    "1", "--profile", "paper", "--out", f"{scratch}/mc2"], {}, mc_runs),
    ("mc-default", [bridge, "simulate", "--monte-carlo", str(mc_runs), "--seed", "1", "--out",
                    f"{scratch}/mcd"], {}, mc_runs),
]


def loadavg():
    with open("/proc/loadavg") as f:
        return float(f.read().split()[0])


def time_own(argv, env):
    """Wall (perf_counter) and CPU (the child's rusage: user + system) of one run."""
    t0 = time.perf_counter()
    p = subprocess.Popen(argv, env={**os.environ, **env}, stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL)
    _, status, ru = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    if os.waitstatus_to_exitcode(status) != 0:
        sys.exit(f"failed: {' '.join(argv)}")
    return wall, ru.ru_utime + ru.ru_stime


def time_hyperfine(argv, env):
    """One run under hyperfine (no shell): its wall, user and system time."""
    report = f"{scratch}/hyperfine.json"
    cmd = " ".join(["env"] + [f"{k}={v}" for k, v in env.items()] + argv) if env else " ".join(argv)
    subprocess.run([hyperfine, "-N", "--runs", "1", "--style", "none", "--export-json", report,
                    cmd], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    with open(report) as f:
        r = json.load(f)["results"][0]
    return r["times"][0], r["user"] + r["system"]


measure = time_hyperfine if hyperfine else time_own
samples = {name: {"wall": [], "cpu": []} for name, *_ in commands}
loads = []
started = datetime.now(timezone.utc)
for rep in range(reps + 1):  # round 0 is the warm-up
    for name, argv, env, runs in commands:
        loads.append(loadavg())
        wall, cpu = measure(argv, env)
        if rep > 0:
            samples[name]["wall"].append(wall)
            samples[name]["cpu"].append(cpu)
        print(f"{'warm-up' if rep == 0 else f'round {rep}'}: {name:<11} wall {wall:8.3f} s"
              f"  cpu {cpu:8.3f} s  (load {loads[-1]:.2f})", file=sys.stderr)
loads.append(loadavg())
ended = datetime.now(timezone.utc)

rows = []
for name, argv, env, runs in commands:
    s = samples[name]
    rows.append({
        "name": name,
        "command": " ".join([f"{k}={v}" for k, v in env.items()] + [os.path.relpath(a, root) if a.startswith(root) else a for a in argv]),
        "runs_per_process": runs,
        "wall_s": s["wall"],
        "cpu_s": s["cpu"],
        "wall_median_s": statistics.median(s["wall"]),
        "cpu_median_s": statistics.median(s["cpu"]),
    })
ref = rows[0]
for r in rows:
    n = r["runs_per_process"]
    r["wall_per_run_median_s"] = r["wall_median_s"] / n
    r["cpu_per_run_median_s"] = r["cpu_median_s"] / n
    r["ratio_wall"] = ref["wall_per_run_median_s"] / r["wall_per_run_median_s"]
    r["ratio_cpu"] = ref["cpu_per_run_median_s"] / r["cpu_per_run_median_s"]

result = {
    "started_utc": started.isoformat(timespec="seconds"),
    "ended_utc": ended.isoformat(timespec="seconds"),
    "timer": f"hyperfine ({subprocess.run([hyperfine, '--version'], capture_output=True, text=True).stdout.strip()})" if hyperfine else "own loop (perf_counter, rusage)",
    "repetitions": reps,
    "mc_runs": mc_runs,
    "cpus": os.cpu_count(),
    "python": platform.python_version(),
    "numpy": subprocess.run([py, "-c", "import numpy; print(numpy.__version__)"], capture_output=True, text=True).stdout.strip(),
    "load_average_1min": {"min": min(loads), "max": max(loads), "samples": loads},
    "commands": rows,
}
with open(f"{out}/results.json", "w") as f:
    json.dump(result, f, indent=2)


def ms(x):
    return f"{x * 1e3:,.1f} ms" if x < 1 else f"{x:,.2f} s"


lines = [
    f"{result['started_utc']} to {result['ended_utc']}, {reps} rounds (after one warm-up), "
    f"interleaved; timer: {result['timer']}; {result['cpus']} CPUs; Python {result['python']}, "
    f"numpy {result['numpy']}",
    f"load average (1 min) around the runs: {min(loads):.2f}-{max(loads):.2f}",
    "",
    f"{'command':<11} {'wall median (min-max) per process':<36} {'CPU median (min-max)':<32} "
    f"{'wall / 30-s run':>16} {'CPU / 30-s run':>15} {'python / it (wall, CPU)':>24}",
]
for r in rows:
    w, c = r["wall_s"], r["cpu_s"]
    lines.append(
        f"{r['name']:<11} {ms(r['wall_median_s']) + ' (' + ms(min(w)) + '-' + ms(max(w)) + ')':<36} "
        f"{ms(r['cpu_median_s']) + ' (' + ms(min(c)) + '-' + ms(max(c)) + ')':<32} "
        f"{ms(r['wall_per_run_median_s']):>16} {ms(r['cpu_per_run_median_s']):>15} "
        f"{r['ratio_wall']:>11,.0f}x {r['ratio_cpu']:>10,.0f}x")
lines.append("")
for r in rows:
    lines.append(f"{r['name']:<11} {r['command']}")
lines.append(f"\n-> {out}/results.json")
text = "\n".join(lines)
with open(f"{out}/summary.txt", "w") as f:
    f.write(text + "\n")
print(text)
EOF
