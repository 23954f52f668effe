"""Three formations on one router: three bridges, each with its own built-in plant and its own
formation name (``alpha``, ``beta``, ``gamma``), a router (``bridge router``) and the fleet
server (``bridge fleet``), every one a process of its own on free ports of 127.0.0.1; the
user's script (``examples/fleet_client.py``, eclipse-zenoh) and the fleet server's API as
the clients.

* both see all three; the client starts alpha, the fleet server beta and gamma; the client
  follows alpha's telemetry and changes beta's formation; both stop them;
* commands unauthenticated, wrongly signed and replayed are refused with the API's 401, change
  nothing, and are counted in the bridge's ``/api/v1/metrics``;
* ``/api/v1/metrics`` parsed by prometheus_client's OpenMetrics parser agrees with
  ``/status`` (a refused pass-through frame from a GCS is among the counts);
* gamma SIGKILLed is shown gone by the fleet server and missing from the client's list
  within 2 s (liveliness); alpha and beta are untouched.

Every wait is bounded; a failure prints the processes' output.
"""

import json
import sys
import time
import urllib.request
from pathlib import Path

import pytest
from prometheus_client.openmetrics.parser import text_string_to_metric_families

from fleet_proc import FleetBridge, FleetServer, free_port, router, wait

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "examples"))
import fleet_client  # noqa: E402

NAMES = ["alpha", "beta", "gamma"]
GCS_PORT = free_port()


@pytest.fixture(scope="module")
def fleet(request):
    port = free_port()
    procs = []
    r = router(port)
    procs.append(r)
    bridges = {}
    try:
        for name in NAMES:
            # alpha listens for a ground station too (its refused frames are counted).
            extra = (f'\n[gcs]\npassthrough = ["udpin://127.0.0.1:{GCS_PORT}"]\n'
                     if name == "alpha" else "")
            bridges[name] = FleetBridge(name, port, extra)
            procs.append(bridges[name].p)
        server = FleetServer(port, {n: b.token for n, b in bridges.items()})
        procs.append(server.p)
        session = fleet_client.open_session(f"tcp/127.0.0.1:{port}")
        yield {"port": port, "bridges": bridges, "server": server, "session": session,
               "router": r}
        session.close()
    finally:
        if request.session.testsfailed:
            for p in procs:
                print(p.output(), file=sys.stderr)
        for b in bridges.values():
            b.stop()
        for p in procs:
            p.stop()


def metrics(bridge):
    """The bridge's metrics: {(sample name, frozenset(labels)): value}."""
    text = bridge.get("/api/v1/metrics").decode()
    out = {}
    for family in text_string_to_metric_families(text):
        for s in family.samples:
            out[(s.name, frozenset(s.labels.items()))] = s.value
    return out


def test_the_client_and_the_fleet_server_see_every_formation(fleet):
    s, server = fleet["session"], fleet["server"]
    wait("the client lists all three",
         lambda: fleet_client.list_formations(s) == NAMES, 20, 0.3)
    # A bridge publishes its status from its start, before its vehicles' first heartbeats:
    # the wait is for each to report its three boats, not only for its first status.
    seen = wait("the fleet server lists all three alive with their three vehicles",
                lambda: (lambda f: f if all(n in f and f[n]["alive"] and f[n]["state"]
                                            and f[n]["vehicles"] == 3
                                            for n in NAMES) else None)(server.formations()[0]),
                20)
    for n in NAMES:
        assert seen[n]["state"] == "idle", seen[n]


def test_unauthenticated_wrong_key_and_replayed_commands_are_refused(fleet):
    s, b = fleet["session"], fleet["bridges"]["alpha"]
    before = metrics(b)
    st, body = fleet_client.command(s, "alpha", "start")
    assert (st, body["field"]) == (401, "attachment"), body
    st, body = fleet_client.command(s, "alpha", "start", key="not-alpha's-key-at-all")
    assert st == 401 and "wrong signature" in body["error"], body
    att = fleet_client.sign(b.token, "alpha", "hold", b"")
    st, body = fleet_client.command(s, "alpha", "hold", attachment=att)
    assert st == 409, body  # authentic: the API's answer to a hold in idle
    st, body = fleet_client.command(s, "alpha", "hold", attachment=att)
    assert st == 401 and body["error"].startswith("replayed"), body
    # The fleet server without its own token is refused by it, before any broker.
    st, body = fleet["server"].call("POST", "/formations/alpha/start", token=False)
    assert st == 401, body
    assert b.status()["state"] == "idle", "nothing changed"
    after = metrics(b)

    def refused(reason, m):
        return m[("bridge_broker_refused_total", frozenset({("reason", reason)}))]

    for reason in ["unauthenticated", "bad_signature", "replayed"]:
        assert refused(reason, after) - refused(reason, before) == 1, reason
    rejected = ("bridge_broker_commands_total", frozenset({("outcome", "rejected")}))
    assert after[rejected] - before[rejected] == 1


def running(server, names):
    f = server.formations()[0]
    return f if all(f[n]["state"] == "running" for n in names) else None


def test_start_follow_change_one_formation_and_stop(fleet):
    s, server, bridges = fleet["session"], fleet["server"], fleet["bridges"]
    assert fleet_client.command(s, "alpha", "start", key=bridges["alpha"].token)[0] == 200
    for n in ["beta", "gamma"]:
        st, body = server.call("POST", f"/formations/{n}/start")
        assert (st, body) == (200, {"ok": True, "request": "start"}), body
    wait("all three running", lambda: running(server, NAMES), 60, 0.25)
    frames = fleet_client.telemetry(s, "alpha", count=10, timeout_s=5)
    assert len(frames) == 10, len(frames)
    assert all(f["state"] == "running" and len(f["usvs"]) == 2 for f in frames)
    new = {"usv_offsets": [[0.0, 0.0], [0.0, 4.0]], "uav_offset": [0.0, 0.0], "altitude": 4.0}
    st, body = fleet_client.command(s, "beta", "formation", key=bridges["beta"].token,
                                    body=json.dumps(new).encode())
    assert (st, body) == (200, {"ok": True, "request": "formation"}), body
    got = json.loads(bridges["beta"].get("/api/v1/formation"))
    assert got["usv_offsets"] == new["usv_offsets"] and got["altitude"] == 4.0, got
    for n in ["alpha", "gamma"]:
        other = json.loads(bridges[n].get("/api/v1/formation"))
        assert other["usv_offsets"] == [[0.0, 0.0], [3.0, 0.0]], (n, other)
    # A bad one through the fleet server: the bridge's own 422, naming the field.
    st, body = server.call("PUT", "/formations/beta/formation", {**new, "altitude": -2})
    assert (st, body["field"]) == (422, "altitude"), body
    st, body = server.call("POST", "/formations/alpha/stop")
    assert st == 200, body
    for n in ["beta", "gamma"]:
        assert fleet_client.command(s, n, "stop", key=bridges[n].token)[0] == 200
    wait("all three stopped",
         lambda: all(v["state"] == "stopped" for v in server.formations()[0].values()), 20)


def test_metrics_parse_and_agree_with_the_status(fleet):
    from pymavlink import mavutil
    a = fleet["bridges"]["alpha"]
    gcs = mavutil.mavlink_connection(f"udpout:127.0.0.1:{GCS_PORT}", source_system=200)
    for _ in range(3):
        # An arm from a GCS not in [gcs] command_sysids: refused and counted.
        gcs.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        time.sleep(0.1)
    wait("alpha counts the refused GCS frames", lambda: a.status()["gcs_refused"] >= 3, 10)
    time.sleep(0.3)  # the next status is published (10 Hz) with the same counts
    for name, b in fleet["bridges"].items():
        m = metrics(b)
        s = b.status()
        assert m[("bridge_gcs_refused_total", frozenset())] == s["gcs_refused"], name
        assert m[("bridge_mission_state", frozenset({("state", s["state"])}))] == 1
        assert m[("bridge_broker_connected", frozenset())] == 1
        assert m[("bridge_broker_published_total", frozenset())] > 0
        for v in s["vehicles"]:
            sysid = ("sysid", str(v["sysid"]))
            assert m[("bridge_vehicle_frames_lost_total", frozenset({sysid}))] == v["link"]["dropped"]
            for reason in ["foreign", "unsigned", "bad_signature", "replayed"]:
                key = ("bridge_vehicle_refused_total", frozenset({sysid, ("reason", reason)}))
                assert m[key] == v["link"]["refused"][reason], (name, v["sysid"], reason)
            assert m[("bridge_vehicle_armed", frozenset({sysid}))] == float(v["armed"])
        frames_in = [v for (n, _), v in m.items() if n == "bridge_link_frames_in_total"]
        assert frames_in and min(frames_in) > 0, name
        lateness = m[("bridge_tick_lateness_seconds_count", frozenset())]
        assert lateness > 0, name
    assert metrics(a)[("bridge_gcs_refused_total", frozenset())] >= 3


def test_a_killed_bridge_is_gone_within_2_s_and_the_others_untouched(fleet):
    s, server, bridges = fleet["session"], fleet["server"], fleet["bridges"]
    before = {n: bridges[n].status() for n in ["alpha", "beta"]}
    bridges["gamma"].p.kill()
    killed = time.monotonic()
    wait("the fleet server shows gamma gone",
         lambda: not server.formations()[0]["gamma"]["alive"], 2.0, 0.05)
    shown = time.monotonic() - killed
    listed = fleet_client.list_formations(s, timeout_s=1.0)
    print(f"gamma SIGKILLed: gone on the fleet server after {shown:.3f} s; "
          f"the client lists {listed}")
    assert listed == ["alpha", "beta"], listed
    f = server.formations()[0]
    for n in ["alpha", "beta"]:
        assert f[n]["alive"], f[n]
        now = bridges[n].status()
        assert now["state"] == before[n]["state"], (n, now["state"])
        assert [v["armed"] for v in now["vehicles"]] == [v["armed"] for v in before[n]["vehicles"]]
    assert f["gamma"]["state"] == "stopped", "the last known state is kept"
