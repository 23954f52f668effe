#!/usr/bin/env python3
"""Pools several `bridge scenarios` runs (their --out directories) into one table of
distributions, all missions and by kind of reference, as docs/results.md quotes it.

    python3 scripts/scenario-pool.py out/scen-calm-s1 out/scen-calm-s2 out/scen-calm-s3

Each cell is p50 / p90 / max over the flown missions (quantiles by rank, as the bridge's
own summary.json computes them), with n measured and how many never reached the figure.
Where a mission's least separation came (at a loss or rejoin, a change, while forming up) is
counted for the missions below their `min_separation_m`, and of those at a loss or rejoin how
many with the lost boat itself one of the two.
"""
import json
import math
import sys
from pathlib import Path


def quantile(v, q):
    if not v:
        return None
    rank = math.ceil(q * len(v))
    return v[min(max(rank, 1), len(v)) - 1]


def cell(values):
    got = sorted(x for x in values if x is not None and math.isfinite(x))
    missing = sum(1 for x in values if x is None or not math.isfinite(x))
    if not got:
        return f"none (missing {missing})"
    fmt = lambda x: f"{x:.3g}"
    s = f"{fmt(quantile(got, 0.5))} / {fmt(quantile(got, 0.9))} / {fmt(got[-1])} (n {len(got)}"
    return s + (f", missing {missing})" if missing else ")")


def where(f):
    """Where a mission's least separation came: at a loss or rejoin (from the cut to 10 s
    after the boat was back in its slot), at a change (from its request to 10 s after its
    boats were in their slots), else while forming up (before the confirmed hold), else
    elsewhere. The events come first: many happen before the formation has first formed.
    At a loss or rejoin, also whether the lost boat was one of the two."""
    t = f["separation"]["at_s"]
    for j in f["rejoins"]:
        back = j["rejoined_at_s"]
        end = back + j["in_slot_s"] if back is not None and j["in_slot_s"] is not None else math.inf
        if j["cut_at_s"] <= t <= end + 10:
            return "a loss or rejoin", j["boat"] in f["separation"]["pair"]
    for c in f["changes"]:
        end = c["at_s"] + (c["in_slot_s"] if c["in_slot_s"] is not None else math.inf)
        if c["at_s"] <= t <= end + 10:
            return "a change", False
    if f.get("formed_s") is None or t < f["formed_s"] + 10:
        return "forming up", False
    return "elsewhere", False


def main(dirs):
    flown = []
    for d in dirs:
        for r in json.loads((Path(d) / "scenarios.json").read_text())["scenarios"]:
            if r["figures"] is not None and r["refused"] is None and r["failed"] is None:
                flown.append(r)
    kinds = ["all", "circle", "line", "polygon"]
    by = {k: [r for r in flown if k == "all" or r["definition"]["kind"] == k] for k in kinds}

    def windows(rs, steady=False):
        return [w for r in rs for w in r["figures"]["windows"] if not steady or not w["events"]]

    rows = [
        ("formed up (s after running)", lambda rs: [r["figures"]["formed_s"] for r in rs]),
        ("window followers RMS (m)", lambda rs: [w["followers_rms_m"] for w in windows(rs)]),
        ("window followers max (m)", lambda rs: [w["followers_max_m"] for w in windows(rs)]),
        ("window leader RMS (m)", lambda rs: [w["leader_rms_m"] for w in windows(rs)]),
        ("window copter horizontal RMS (m)", lambda rs: [w["copter_rms_m"] for w in windows(rs)]),
        ("window with no event: followers RMS (m)",
         lambda rs: [w["followers_rms_m"] for w in windows(rs, True)]),
        ("window with no event: followers max (m)",
         lambda rs: [w["followers_max_m"] for w in windows(rs, True)]),
        ("run copter horizontal RMS (m)", lambda rs: [r["figures"]["copter_rms_m"] for r in rs]),
        ("separation, least (m)", lambda rs: [r["figures"]["separation"]["min_m"] for r in rs]),
        ("separation, least less min_separation_m (m)",
         lambda rs: [r["figures"]["separation"]["min_m"]
                     - r["definition"]["formation"]["min_separation_m"] for r in rs]),
        ("successor leading (s after leaving)",
         lambda rs: [s["leading_s"] for r in rs for s in r["figures"]["successions"]]),
        ("back: in its slot (s after back)",
         lambda rs: [j["in_slot_s"] for r in rs for j in r["figures"]["rejoins"]]),
        ("loss found (s after the cut)",
         lambda rs: [None if j["lost_at_s"] is None else j["lost_at_s"] - j["cut_at_s"]
                     for r in rs for j in r["figures"]["rejoins"]]),
        ("change: in new slots (s)",
         lambda rs: [c["in_slot_s"] for r in rs for c in r["figures"]["changes"]
                     if c["refused"] is None]),
    ]
    print(f"{len(flown)} missions flown, from {', '.join(dirs)}\n")
    print("| figure | " + " | ".join(kinds) + " |")
    print("|---" * (len(kinds) + 1) + "|")
    for name, get in rows:
        print(f"| {name} | " + " | ".join(cell(get(by[k])) for k in kinds) + " |")
    below = [r for r in flown if r["figures"]["separation"]["min_m"]
             < r["definition"]["formation"]["min_separation_m"]]
    counts, with_lost = {}, 0
    for r in below:
        w, lost = where(r["figures"])
        counts[w] = counts.get(w, 0) + 1
        with_lost += lost
    print(f"\n{len(below)} of {len(flown)} missions below min_separation_m; their least "
          "separation came " + ", ".join(f"{n} {w}" for w, n in sorted(counts.items()))
          + f" ({with_lost} of those at a loss or rejoin between the lost boat and another)")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
