#!/usr/bin/env python3
"""The broker's latency with real bridges (docs/fleet.md, "Latency with real bridges"): a
router (`bridge router`) on 127.0.0.1, then per bridge count N and run, N bridges each with
its own built-in plant and formation name (the fleet suite's: two boats and the copter at
50 Hz, telemetry at 10 Hz; tests/python/fleet_proc.py), every mission started over HTTP,
and `broker_load sub` (one subscriber process on uavusv/*/telemetry) for --seconds once all
are running. Each update's latency is its arrival minus its attachment's `t_us` (the Unix
time of the bridge's control tick), so it counts the bridge's publisher task as well as the
router. Prints each run's JSON and, per N, the median and min-max over the runs of p50, p99,
max latency and the updates lost.

    scripts/broker-latency-bridges.py [--runs 3] [--seconds 20] N [N ...]

The binaries: target/debug/bridge and target/debug/examples/broker_load (CARGO_TARGET_DIR
honoured; `cargo build -p bridge --bins --example broker_load`).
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
sys.path.insert(0, str(ROOT / "tests" / "python"))
from fleet_proc import FleetBridge, free_port  # noqa: E402

HZ = 10.0  # the fleet suite's telemetry_rate_hz


def spread(values):
    return {"median": statistics.median(values), "min": min(values), "max": max(values)}


def post(bridge, path):
    req = urllib.request.Request(bridge.base + "/api/v1" + path, data=b"", method="POST")
    req.add_header("Authorization", f"Bearer {bridge.token}")
    with urllib.request.urlopen(req, timeout=10) as r:
        return r.status


def wait_running(bridges, timeout_s):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        states = [b.status()["state"] for b in bridges]
        if all(s == "running" for s in states):
            return
        time.sleep(0.5)
    raise RuntimeError(f"not every bridge running after {timeout_s} s: {states}")


def loadavg():
    return float(Path("/proc/loadavg").read_text().split()[0])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("bridges", type=int, nargs="+")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=20.0)
    a = ap.parse_args()
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target")) / "debug"
    bridge_bin, load = target / "bridge", target / "examples" / "broker_load"
    os.environ.setdefault("BRIDGE_BIN", str(bridge_bin))
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    router = subprocess.Popen([bridge_bin, "router", "--listen", ep], stdout=subprocess.DEVNULL)
    summary = {}
    try:
        time.sleep(1.0)
        for n in a.bridges:
            runs = []
            for r in range(a.runs):
                bridges = []
                try:
                    for k in range(n):
                        bridges.append(FleetBridge(f"f{r}x{k}", port))
                    for b in bridges:
                        post(b, "/mission/start")
                    wait_running(bridges, 120.0)
                    load_before = loadavg()
                    out = subprocess.run(
                        [load, "sub", "--router", ep, "--seconds", str(a.seconds),
                         "--skip", "2"], capture_output=True, text=True, timeout=a.seconds + 60,
                        check=True).stdout
                    states = [b.status()["state"] for b in bridges]
                finally:
                    for b in bridges:
                        b.stop()
                res = json.loads(out.strip().splitlines()[-1])
                res.update(n=n, run=r + 1, load=[load_before, loadavg()], states=states)
                print(json.dumps(res), flush=True)
                runs.append(res)
            summary[n] = {
                "formations_seen": [x["formations"] for x in runs],
                "expected_updates": n * HZ * a.seconds,
                "updates": spread([x["updates"] for x in runs]),
                "lost": [x["lost"] for x in runs],
                "p50_ms": spread([x["latency_ms"]["p50"] for x in runs]),
                "p99_ms": spread([x["latency_ms"]["p99"] for x in runs]),
                "max_ms": spread([x["latency_ms"]["max"] for x in runs]),
                "states_at_end": [x["states"] for x in runs],
            }
            print(json.dumps({"summary": n, **summary[n]}), flush=True)
    finally:
        router.terminate()
        router.wait(timeout=10)
    return 0


if __name__ == "__main__":
    sys.exit(main())
