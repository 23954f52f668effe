#!/usr/bin/env python3
"""A user's script against the formations on a Zenoh router (``eclipse-zenoh==1.10.2``).

It lists the formations it sees (their liveliness tokens ``uavusv/<name>/alive``), follows
one formation's telemetry (``uavusv/<name>/telemetry``), and sends it signed commands
(``uavusv/<name>/cmd/<command>``): a formation change and a stop, signed with the
formation's key (its ``[broker] key``, or its bridge's API token) as docs/fleet.md
describes::

    python3 examples/fleet_client.py --router tcp/127.0.0.1:7447 list
    python3 examples/fleet_client.py --router tcp/127.0.0.1:7447 watch alpha --seconds 3
    python3 examples/fleet_client.py --router tcp/127.0.0.1:7447 --key KEY \\
        formation alpha '{"usv_offsets": [[0,0],[3,0],[-1.5,0],[0,1]], "uav_offset": [0,0], "altitude": 6}'
    python3 examples/fleet_client.py --router tcp/127.0.0.1:7447 --key KEY stop alpha
    python3 examples/fleet_client.py --router tcp/127.0.0.1:7447 --key KEY demo alpha

The key may also come from ``FLEET_KEY``. Each command prints the bridge's answer: the HTTP
status its API would give and its JSON (``{"ok": true, "request": "stop"}``, or
``{"error": ..., "field": ...}``); the script exits 1 when a command is refused.
"""

import argparse
import hashlib
import hmac
import json
import os
import secrets
import sys
import time

import zenoh

ROOT = "uavusv"
SCHEME = "uavusv-hmac-v1"


def open_session(router):
    """A Zenoh client session of the router at ``router`` (multicast scouting off)."""
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([router]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    return zenoh.open(conf)


def sign(key, formation, command, body, ts_ms=None, nonce=None):
    """The attachment of a command: ``uavusv-hmac-v1 <unix ms> <nonce> <HMAC-SHA256>`` over
    the formation, the command, the timestamp, the nonce and the body, with the key."""
    ts_ms = int(time.time() * 1000) if ts_ms is None else ts_ms
    nonce = secrets.token_hex(16) if nonce is None else nonce
    msg = f"uavusv-cmd-v1\n{formation}\n{command}\n{ts_ms}\n{nonce}\n".encode() + body
    mac = hmac.new(key.encode(), msg, hashlib.sha256).hexdigest()
    return f"{SCHEME} {ts_ms} {nonce} {mac}"


def list_formations(session, timeout_s=2.0):
    """The names of the formations whose liveliness token is on the router, sorted."""
    names = set()
    for reply in session.liveliness().get(f"{ROOT}/*/alive", timeout=timeout_s):
        if reply.ok is not None:
            parts = str(reply.ok.key_expr).split("/")
            if len(parts) == 3:
                names.add(parts[1])
    return sorted(names)


def telemetry(session, name, count=5, timeout_s=5.0):
    """The next ``count`` telemetry updates of formation ``name`` (parsed JSON), at most
    ``timeout_s`` of waiting."""
    frames = []
    sub = session.declare_subscriber(f"{ROOT}/{name}/telemetry")
    try:
        deadline = time.monotonic() + timeout_s
        while len(frames) < count and time.monotonic() < deadline:
            sample = sub.try_recv()
            if sample is None:
                time.sleep(0.01)
                continue
            assert str(sample.encoding) == "application/json;schema=Telemetry", sample.encoding
            frames.append(json.loads(sample.payload.to_bytes()))
    finally:
        sub.undeclare()
    return frames


def status_of(encoding):
    """The HTTP status an error reply's encoding carries (``...;status=409``)."""
    for part in str(encoding).split(";"):
        if part.strip().startswith("status="):
            return int(part.strip()[len("status="):])
    return 502


def command(session, name, cmd, key=None, body=b"", attachment=None, timeout_s=5.0):
    """Sends command ``cmd`` to formation ``name``, signed with ``key`` (or with the
    ``attachment`` given, to try a forged or replayed one); (HTTP status, JSON answer), or
    (None, None) when no bridge answered."""
    if attachment is None and key is not None:
        attachment = sign(key, name, cmd, body)
    kwargs = {"payload": body, "timeout": timeout_s}
    if attachment is not None:
        kwargs["attachment"] = attachment
    for reply in session.get(f"{ROOT}/{name}/cmd/{cmd}", **kwargs):
        if reply.ok is not None:
            return 200, json.loads(reply.ok.payload.to_bytes())
        return status_of(reply.err.encoding), json.loads(reply.err.payload.to_bytes())
    return None, None


def say(cmd, status, answer):
    print(f"{cmd}: {status} {json.dumps(answer)}")
    return status == 200


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--router", default="tcp/127.0.0.1:7447")
    p.add_argument("--key", default=os.environ.get("FLEET_KEY"),
                   help="the formation's command key (default $FLEET_KEY)")
    sub = p.add_subparsers(dest="what", required=True)
    sub.add_parser("list")
    w = sub.add_parser("watch")
    w.add_argument("name")
    w.add_argument("--seconds", type=float, default=3.0)
    for c in ["start", "hold", "resume", "stop"]:
        sub.add_parser(c).add_argument("name")
    f = sub.add_parser("formation")
    f.add_argument("name")
    f.add_argument("json")
    d = sub.add_parser("demo", help="list, follow the telemetry, change the formation, stop")
    d.add_argument("name")
    a = p.parse_args(argv)
    needs_key = a.what not in ("list", "watch")
    if needs_key and not a.key:
        p.error("--key (or FLEET_KEY) is needed to command a formation")
    with open_session(a.router) as s:
        if a.what == "list":
            for n in list_formations(s):
                print(n)
            return 0
        if a.what == "watch":
            frames = telemetry(s, a.name, count=10**9, timeout_s=a.seconds)
            for t in frames:
                print(json.dumps({"t_s": t["t_s"], "state": t["state"],
                                  "errors_m": [u["error_m"] for u in t["usvs"]]}))
            print(f"{len(frames)} updates in {a.seconds} s", file=sys.stderr)
            return 0 if frames else 1
        if a.what == "formation":
            return 0 if say("formation", *command(s, a.name, "formation", a.key, a.json.encode())) else 1
        if a.what == "demo":
            names = list_formations(s)
            print("formations:", " ".join(names))
            if a.name not in names:
                print(f"{a.name} is not on the router", file=sys.stderr)
                return 1
            frames = telemetry(s, a.name, count=5)
            print(f"{len(frames)} telemetry updates of {a.name}, last at t {frames[-1]['t_s']:.2f} s"
                  if frames else f"no telemetry from {a.name}")
            n = len(frames[-1]["usvs"]) if frames else 4
            body = {"usv_offsets": [[0.0, 2.0 * i] for i in range(n)],
                    "uav_offset": [0.0, 0.0], "altitude": 6.0}
            ok = say("formation", *command(s, a.name, "formation", a.key, json.dumps(body).encode()))
            ok &= say("stop", *command(s, a.name, "stop", a.key))
            return 0 if ok else 1
        return 0 if say(a.what, *command(s, a.name, a.what, a.key)) else 1


if __name__ == "__main__":
    sys.exit(main())
