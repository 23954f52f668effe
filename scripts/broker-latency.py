#!/usr/bin/env python3
"""The broker's latency and capacity figures (docs/fleet.md, "Figures"): a router
(`bridge router`) on 127.0.0.1, then per count N and run, one subscriber process on
uavusv/*/telemetry (`broker_load sub`) and N formations publishing:

* by default synthetic ones, `broker_load pub` (N formations at --hz, each its own client
  session, in a second process);
* with --bridges, N running bridges, each with its own built-in plant and formation name
  (the fleet suite's: two boats and the copter at 50 Hz, telemetry at 10 Hz;
  tests/python/fleet_proc.py), every mission started over HTTP and running before the
  subscriber's window; each bridge's control rate over the window (its control ticks,
  the count of `bridge_tick_lateness_seconds` in GET /api/v1/metrics, before and after,
  over the seconds between) and the share of its ticks more than 10 ms and 25 ms late
  (that histogram's buckets).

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
import re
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


def ticks(bridge):
    """(monotonic time, tick count, {bucket edge in s: cumulative count}) of a bridge's
    control tick lateness histogram (GET /api/v1/metrics, Prometheus text)."""
    text = bridge.get("/api/v1/metrics").decode()
    at = time.monotonic()
    count, buckets = None, {}
    for line in text.splitlines():
        if line.startswith("bridge_tick_lateness_seconds_count"):
            count = float(line.split()[-1])
        m = re.match(r'bridge_tick_lateness_seconds_bucket\{le="([^"]+)"\} (\S+)', line)
        if m:
            buckets[float(m.group(1))] = float(m.group(2))
    if count is None:
        raise RuntimeError(f"{bridge.name}: no bridge_tick_lateness_seconds_count")
    return at, count, buckets


def control_rates(before, after):
    """Per bridge: ticks per second between the two snapshots and the shares of those ticks
    more than 10 ms and 25 ms late."""
    out = []
    for (t0, c0, b0), (t1, c1, b1) in zip(before, after):
        n = c1 - c0
        late = {f"late_over_{int(edge * 1000)}ms": (n - (b1[edge] - b0[edge])) / n if n else None
                for edge in (0.01, 0.025)}
        out.append({"hz": n / (t1 - t0), **late})
    return out


def bridges_run(load, port, n, r, a):
    """One run with N running bridges: the subscriber's JSON, with the load average before
    and after the window and each mission's state at its end."""
    from fleet_proc import FleetBridge, wait

    ep = f"tcp/127.0.0.1:{port}"
    bridges = []
    try:
        for k in range(n):
            bridges.append(FleetBridge(f"f{r}x{k}", port))
        for b in bridges:
            post(b, "/mission/start")
        wait("every mission running",
             lambda: all(b.status()["state"] == "running" for b in bridges), 120.0, 0.5)
        before = loadavg()
        snap0 = [ticks(b) for b in bridges]
        out = subprocess.run(
            [load, "sub", "--router", ep, "--seconds", str(a.seconds), "--skip", "2"],
            capture_output=True, text=True, timeout=a.seconds + 60, check=True).stdout
        snap1 = [ticks(b) for b in bridges]
        states = [b.status()["state"] for b in bridges]
    finally:
        # Signalled all at once: each bridge's stop waits for its vehicles, one after
        # another that is minutes for a hundred.
        for b in bridges:
            b.p.terminate()
        for b in bridges:
            b.stop()
    res = json.loads(out.strip().splitlines()[-1])
    rates = control_rates(snap0, snap1)
    res.update(load=[before, loadavg()], states=states,
               control_hz=spread([x["hz"] for x in rates]),
               late_over_10ms_max=max(x["late_over_10ms"] for x in rates),
               late_over_25ms_max=max(x["late_over_25ms"] for x in rates))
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
    from fleet_proc import free_port, router

    if a.bridges:
        a.hz = BRIDGES_HZ

    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    rtr = router(port)
    summary = {}
    try:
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
            if a.bridges:
                summary[n]["control_hz_min"] = [x["control_hz"]["min"] for x in runs]
                summary[n]["control_hz_median"] = [x["control_hz"]["median"] for x in runs]
                summary[n]["late_over_10ms_max"] = [x["late_over_10ms_max"] for x in runs]
            print(json.dumps({"summary": n, **summary[n]}), flush=True)
    finally:
        rtr.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
