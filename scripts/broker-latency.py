#!/usr/bin/env python3
"""The broker's latency and capacity figures (docs/fleet.md, "Figures"): a router
(`bridge router`) on 127.0.0.1, then per count N and run, one subscriber process on
uavusv/*/telemetry (`broker_load sub`) and N formations publishing:

* by default synthetic ones, `broker_load pub` (N formations at --hz, each its own client
  session, in a second process);
* with --bridges, N running bridges, each with its own built-in plant and formation name
  (the fleet suite's: two boats and the copter at 50 Hz, telemetry at 10 Hz;
  tests/python/fleet_proc.py), every mission started over HTTP and running before the
  subscriber's window.

Each update's latency is its arrival minus its attachment's `t_us` (the Unix time of the
control tick it reports; for a bridge that counts its publisher task as well as the router).
Prints each run's JSON and, per N, the median and min-max over the runs of p50, p99, max
latency and the updates lost.

    scripts/broker-latency.py [--runs 3] [--hz 10] [--seconds 20] N [N ...]
    scripts/broker-latency.py --bridges [--runs 3] [--seconds 20] N [N ...]

The binaries: target/debug/bridge and target/debug/examples/broker_load (CARGO_TARGET_DIR
honoured; `cargo build -p bridge --bins --example broker_load`), or --profile release for
target/release.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BRIDGES_HZ = 10.0  # the fleet suite's telemetry_rate_hz


def spread(values):
    return {"median": statistics.median(values), "min": min(values), "max": max(values)}


def loadavg():
    return float(Path("/proc/loadavg").read_text().split()[0])


def synthetic_run(load, ep, n, a):
    """One run of `broker_load pub` with N formations: the subscriber's JSON."""
    # Sessions open before the window: the subscriber measures from 3 s (plus a little per
    # formation) after its start for --seconds.
    skip = 3.0 + n / 50.0
    sub = subprocess.Popen(
        [load, "sub", "--router", ep, "--seconds", str(a.seconds), "--skip", str(skip)],
        stdout=subprocess.PIPE, text=True)
    time.sleep(1.0)
    subprocess.run(
        [load, "pub", "--router", ep, "--formations", str(n), "--hz", str(a.hz),
         "--seconds", str(a.seconds + skip + 2.0)],
        stderr=subprocess.DEVNULL, check=True)
    out, _ = sub.communicate(timeout=60)
    return json.loads(out.strip().splitlines()[-1])


def post(bridge, path):
    req = urllib.request.Request(bridge.base + "/api/v1" + path, data=b"", method="POST")
    req.add_header("Authorization", f"Bearer {bridge.token}")
    with urllib.request.urlopen(req, timeout=10) as r:
        return r.status


def wait_running(bridges, timeout_s):
    deadline = time.monotonic() + timeout_s
    states = []
    while time.monotonic() < deadline:
        states = [b.status()["state"] for b in bridges]
        if all(s == "running" for s in states):
            return
        time.sleep(0.5)
    raise RuntimeError(f"not every bridge running after {timeout_s} s: {states}")


def bridges_run(load, port, n, r, a):
    """One run with N running bridges: the subscriber's JSON, with the load average before
    and after the window and each mission's state at its end."""
    from fleet_proc import FleetBridge

    ep = f"tcp/127.0.0.1:{port}"
    bridges = []
    try:
        for k in range(n):
            bridges.append(FleetBridge(f"f{r}x{k}", port))
        for b in bridges:
            post(b, "/mission/start")
        wait_running(bridges, 120.0)
        before = loadavg()
        out = subprocess.run(
            [load, "sub", "--router", ep, "--seconds", str(a.seconds), "--skip", "2"],
            capture_output=True, text=True, timeout=a.seconds + 60, check=True).stdout
        states = [b.status()["state"] for b in bridges]
    finally:
        for b in bridges:
            b.stop()
    res = json.loads(out.strip().splitlines()[-1])
    res.update(load=[before, loadavg()], states=states)
    return res


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("formations", type=int, nargs="+")
    ap.add_argument("--bridges", action="store_true",
                    help="running bridges with their own plants, not broker_load pub")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--hz", type=float, default=10.0)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--profile", default="debug")
    a = ap.parse_args()
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target")) / a.profile
    bridge, load = target / "bridge", target / "examples" / "broker_load"
    # The fleet suite's processes (tests/python/fleet_proc.py), from these binaries.
    os.environ["BRIDGE_BIN"] = str(bridge)
    sys.path.insert(0, str(ROOT / "tests" / "python"))
    from fleet_proc import free_port

    if a.bridges:
        a.hz = BRIDGES_HZ

    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    router = subprocess.Popen([bridge, "router", "--listen", ep], stdout=subprocess.DEVNULL)
    summary = {}
    try:
        time.sleep(1.0)
        for n in a.formations:
            runs = []
            for r in range(a.runs):
                res = bridges_run(load, port, n, r, a) if a.bridges else synthetic_run(
                    load, ep, n, a)
                res["n"], res["run"] = n, r + 1
                print(json.dumps(res), flush=True)
                runs.append(res)
            summary[n] = {
                "formations_seen": [x["formations"] for x in runs],
                "expected_updates": n * a.hz * a.seconds,
                "updates": spread([x["updates"] for x in runs]),
                "lost": [x["lost"] for x in runs],
                "p50_ms": spread([x["latency_ms"]["p50"] for x in runs]),
                "p99_ms": spread([x["latency_ms"]["p99"] for x in runs]),
                "max_ms": spread([x["latency_ms"]["max"] for x in runs]),
            }
            print(json.dumps({"summary": n, **summary[n]}), flush=True)
    finally:
        router.terminate()
        router.wait(timeout=10)
    return 0


if __name__ == "__main__":
    sys.exit(main())
