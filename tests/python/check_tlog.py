"""The bridge's .tlog reads back with pymavlink and holds every frame it sent.

Run by tests/tests/tlog.rs after a short mission against the built-in plant:

    .venv/bin/python tests/python/check_tlog.py FILE.tlog EXPECTED.json

(a script, not a pytest module: it needs the bridge's log of a run).
EXPECTED.json: {"frames_in": N, "frames_out": M, "gcs_sysid": 255}, the bridge's own counts.
"""

import json
import os
import sys

os.environ.setdefault("MAVLINK20", "1")  # parse MAVLink 2 (and 1) frames

from pymavlink import mavutil  # noqa: E402


def read_tlog(path):
    """Counts of what pymavlink reads: total, from the GCS id, bad data, per type."""
    log = mavutil.mavlink_connection(path, dialect="ardupilotmega")
    counts = {"total": 0, "bad": 0, "by_sys": {}, "by_type": {}}
    last_ts = 0.0
    monotonic = True
    while True:
        m = log.recv_msg()
        if m is None:
            break
        t = m.get_type()
        if t == "BAD_DATA":
            counts["bad"] += 1
            continue
        counts["total"] += 1
        sys_id = m.get_srcSystem()
        counts["by_sys"][sys_id] = counts["by_sys"].get(sys_id, 0) + 1
        counts["by_type"][t] = counts["by_type"].get(t, 0) + 1
        ts = getattr(m, "_timestamp", 0.0)
        if ts + 1e-6 < last_ts:
            monotonic = False
        last_ts = max(last_ts, ts)
    counts["monotonic"] = monotonic
    return counts


def check(path, expected):
    c = read_tlog(path)
    out = c["by_sys"].get(expected.get("gcs_sysid", 255), 0)
    summary = (
        f"read {c['total']} messages ({c['bad']} bad), {out} from the bridge; "
        f"expected {expected['frames_in']} in + {expected['frames_out']} out; "
        f"types {sorted(c['by_type'])}"
    )
    print(summary)
    assert c["bad"] == 0, summary
    assert out == expected["frames_out"], summary
    assert c["total"] == expected["frames_in"] + expected["frames_out"], summary
    assert c["monotonic"], "timestamps go backwards"
    for t in ["HEARTBEAT", "COMMAND_LONG", "COMMAND_ACK", "LOCAL_POSITION_NED"]:
        assert c["by_type"].get(t, 0) > 0, f"no {t} in the log"
    return c


if __name__ == "__main__":
    if len(sys.argv) != 3:
        print(__doc__)
        sys.exit(2)
    with open(sys.argv[2]) as f:
        check(sys.argv[1], json.load(f))
