#!/usr/bin/env python3
"""The broker's latency and capacity figures (docs/fleet.md, "Figures"): a router
(`bridge router`) on 127.0.0.1, then per formation count N and run, `broker_load sub` (one
subscriber process on uavusv/*/telemetry) and `broker_load pub` (N formations at --hz, each
its own client session, in a second process). Prints each run's JSON and, per N, the median
and min-max over the runs of p50, p99, max latency and the updates lost.

    scripts/broker-latency.py [--runs 3] [--hz 10] [--seconds 20] N [N ...]

The binaries: target/debug/bridge and target/debug/examples/broker_load (CARGO_TARGET_DIR
honoured; `cargo build -p bridge --example broker_load` and `cargo build -p bridge`), or
--profile release for target/release.
"""

import argparse
import json
import os
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def spread(values):
    return {"median": statistics.median(values), "min": min(values), "max": max(values)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("formations", type=int, nargs="+")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--hz", type=float, default=10.0)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--profile", default="debug")
    a = ap.parse_args()
    root = Path(__file__).resolve().parents[1]
    target = Path(os.environ.get("CARGO_TARGET_DIR", root / "target")) / a.profile
    bridge, load = target / "bridge", target / "examples" / "broker_load"
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    router = subprocess.Popen([bridge, "router", "--listen", ep], stdout=subprocess.DEVNULL)
    summary = {}
    try:
        time.sleep(1.0)
        for n in a.formations:
            runs = []
            for r in range(a.runs):
                # Sessions open before the window: the subscriber measures from 3 s (plus
                # a little per formation) after its start for --seconds.
                skip = 3.0 + n / 50.0
                sub = subprocess.Popen(
                    [load, "sub", "--router", ep, "--seconds", str(a.seconds),
                     "--skip", str(skip)], stdout=subprocess.PIPE, text=True)
                time.sleep(1.0)
                pub = subprocess.run(
                    [load, "pub", "--router", ep, "--formations", str(n), "--hz", str(a.hz),
                     "--seconds", str(a.seconds + skip + 2.0)],
                    stderr=subprocess.DEVNULL, check=True)
                out, _ = sub.communicate(timeout=60)
                res = json.loads(out.strip().splitlines()[-1])
                res["n"], res["run"] = n, r + 1
                print(json.dumps(res), flush=True)
                runs.append(res)
            summary[n] = {
                "formations_seen": [x["formations"] for x in runs],
                "expected_updates": n * a.hz * a.seconds,
                "updates": spread([x["updates"] for x in runs]),
                "lost": spread([x["lost"] for x in runs]),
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
