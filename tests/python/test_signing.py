"""MAVLink 2 signing against real pymavlink (its ``setup_signing`` / ``mav.signing``), both
ends of a vehicle link:

* the plant (``SITL_PLANT_BIN``, one boat signing with ``--signing-key-file 0=FILE``): a
  pymavlink ground station with the key verifies the plant's frames (good signatures only,
  the plant's link id); one with another key rejects every frame as a bad signature; one
  without a key sees the frames carry a signature and cannot check them. A DO_SET_MODE signed with the
  key is acknowledged and obeyed (the HEARTBEAT shows HOLD); the same command unsigned or
  signed with another key is not (no COMMAND_ACK, the mode stays).
* the bridge (``BRIDGE_BIN serve --config``, one boat on a ``udpin://`` link with
  ``signing_key_file`` and ``signing_link_id``): pymavlink plays the boat. Its HEARTBEATs
  unsigned or signed with another key are refused and counted in the vehicle's
  ``link.refused`` (``unsigned``, ``bad_signature``) and the vehicle is never heard; signed
  with the key, the vehicle shows up in GET /api/v1/status (heartbeat age, mode, armed). The
  bridge's own frames (its stream requests, its heartbeat) verify in pymavlink with the key,
  carrying the configured link id.

Every wait is bounded; the processes are stopped whatever happens.
"""

import json
import secrets
import socket
import tempfile
import time
import urllib.request
from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mav2

from bridge_proc import Bridge, wait_http
from plant_proc import running_plant

REPO = Path(__file__).resolve().parents[2]
ROVER_HOLD = 4
BRIDGE_LINK_ID = 7


def v2_connection(url, sysid, compid):
    """A pymavlink connection speaking MAVLink 2 (signing exists only there), without
    switching the process-wide dialect that the other test modules use."""
    conn = mavutil.mavlink_connection(url, source_system=sysid, source_component=compid,
                                      autoreconnect=False)
    conn.mav = mav2.MAVLink(conn, srcSystem=sysid, srcComponent=compid)
    conn.mav.robust_parsing = True
    conn.WIRE_PROTOCOL_VERSION = "2.0"
    return conn


def key_file(directory, name):
    """A fresh 32-byte key: (its bytes, the path of its hex file)."""
    key = secrets.token_bytes(32)
    path = Path(directory) / name
    path.write_text(key.hex() + "\n")
    return key, path


def drain(conn, seconds, types=None):
    """Every message (of `types`) received within `seconds`."""
    out = []
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        m = conn.recv_match(type=types, blocking=True,
                            timeout=max(0.05, deadline - time.monotonic()))
        if m is not None and m.get_type() != "BAD_DATA":
            out.append(m)
    return out


def wait_for(conn, mtype, timeout_s, cond=lambda m: True):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        m = conn.recv_match(type=mtype, blocking=True,
                            timeout=max(0.05, deadline - time.monotonic()))
        if m is not None and cond(m):
            return m
    return None


def set_mode(conn, target, mode):
    conn.mav.command_long_send(target, 1, mavutil.mavlink.MAV_CMD_DO_SET_MODE, 0,
                               mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode,
                               0, 0, 0, 0, 0)


def mode_ack(conn, timeout_s):
    return wait_for(conn, "COMMAND_ACK", timeout_s,
                    lambda m: m.command == mavutil.mavlink.MAV_CMD_DO_SET_MODE)


def free_port(kind=socket.SOCK_STREAM):
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def keys():
    with tempfile.TemporaryDirectory(prefix="signing-") as d:
        yield d, key_file(d, "vehicle.key"), key_file(d, "other.key")


@pytest.fixture(scope="module")
def signed_plant(keys):
    """One boat signing with the vehicle key; its TCP port."""
    _, (_, path), _ = keys
    base = free_port()
    args = ["--usvs", "1", "--no-uav", "--base-port", str(base),
            "--ready-after", "1", "--startup-mode-after", "0.5",
            "--signing-key-file", f"0={path}"]
    try:
        with running_plant(args, base):
            yield base
    except RuntimeError as e:
        pytest.fail(str(e))


def three_ground_stations(keys, port):
    """Connections to the plant at ``port`` as systems 255, 254 and 253: signing with the
    vehicle's key (link 1), with another key (link 2), and not signing."""
    _, (key, _), (other, _) = keys
    good = v2_connection(f"tcp:127.0.0.1:{port}", 255, 190)
    wrong = v2_connection(f"tcp:127.0.0.1:{port}", 254, 190)
    unsigned = v2_connection(f"tcp:127.0.0.1:{port}", 253, 190)
    good.setup_signing(key, sign_outgoing=True, link_id=1)
    wrong.setup_signing(other, sign_outgoing=True, link_id=2)
    return good, wrong, unsigned


def test_pymavlink_verifies_the_plants_signed_frames(keys, signed_plant):
    good, wrong, keyless = three_ground_stations(keys, signed_plant)
    try:
        seen_good = drain(good, 3.0)
        seen_wrong = drain(wrong, 0.5)
        seen_keyless = drain(keyless, 0.5)
        # With the key: frames accepted, every one signed and verified, none refused.
        assert len(seen_good) > 10, seen_good
        assert any(m.get_type() == "HEARTBEAT" for m in seen_good)
        assert all(m._signed for m in seen_good)
        assert good.mav.signing.goodsig_count >= len(seen_good)
        assert good.mav.signing.badsig_count == 0
        # With another key: every frame is a bad signature, none delivered.
        assert seen_wrong == []
        assert wrong.mav.signing.badsig_count > 10
        assert wrong.mav.signing.goodsig_count == 0
        # Without a key: the frames arrive carrying a signature (the incompatibility flag
        # of a signed frame) that pymavlink cannot check, so none counts as verified.
        assert seen_keyless
        assert all(m.get_msgbuf()[2] & 0x01 and not m._signed for m in seen_keyless)
        assert keyless.mav.signing.goodsig_count == 0
    finally:
        for c in (good, wrong, keyless):
            c.close()


def test_the_plant_obeys_only_commands_signed_with_its_key(keys, signed_plant):
    good, wrong, unsigned = three_ground_stations(keys, signed_plant)
    try:
        hb = wait_for(good, "HEARTBEAT", 10)
        assert hb is not None, "no heartbeat"
        # Past the start-up mode (applied 0.5 s after start), which would undo a change.
        time.sleep(1.0)
        start_mode = wait_for(good, "HEARTBEAT", 5).custom_mode
        assert start_mode != ROVER_HOLD
        # Unsigned and wrongly signed: no answer (the keyless connection reads the plant's
        # frames, it would see an ACK) and the mode stays.
        for _ in range(3):
            set_mode(unsigned, 1, ROVER_HOLD)
            set_mode(wrong, 1, ROVER_HOLD)
            time.sleep(0.2)
        assert mode_ack(unsigned, 2.0) is None
        modes = [m.custom_mode for m in drain(good, 2.0, "HEARTBEAT")]
        assert modes and all(m == start_mode for m in modes), modes
        # Signed with the key: acknowledged and obeyed.
        set_mode(good, 1, ROVER_HOLD)
        ack = mode_ack(good, 5.0)
        assert ack is not None and ack.result == mavutil.mavlink.MAV_RESULT_ACCEPTED, ack
        assert wait_for(good, "HEARTBEAT", 5, lambda m: m.custom_mode == ROVER_HOLD)
        assert good.mav.signing.badsig_count == 0
    finally:
        for c in (good, wrong, unsigned):
            c.close()


@pytest.fixture(scope="module")
def signing_bridge(keys):
    """The bridge with one boat (sysid 1) on a signing udpin:// link; (bridge, UDP port)."""
    d, (_, path), _ = keys
    port = free_port(socket.SOCK_DGRAM)
    config = Path(d) / "bridge.toml"
    config.write_text(f"""
[[vehicles]]
sysid = 1
kind = "usv"
endpoint = "udpin://127.0.0.1:{port}"
signing_key_file = "{path}"
signing_link_id = {BRIDGE_LINK_ID}

[formation]
usv_offsets = [[0.0, 0.0]]
uav_offset = [0.0, 0.0]
altitude = 5.0

[recording]
dir = "{Path(d) / 'logs'}"
""")
    b = Bridge(args=["serve", "--config", str(config), "--bind", "127.0.0.1:0"])
    try:
        wait_http(f"{b.base}/api/v1/status")
        yield b, port
    finally:
        b.stop()


def boat_status(bridge):
    req = urllib.request.Request(f"{bridge.base}/api/v1/status",
                                 headers={"Authorization": f"Bearer {bridge.token}"})
    with urllib.request.urlopen(req, timeout=5) as r:
        status = json.load(r)
    (boat,) = [v for v in status["vehicles"] if v["sysid"] == 1]
    return boat


def heartbeats(conn, seconds, hz=10):
    for _ in range(int(seconds * hz)):
        conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_SURFACE_BOAT,
                                mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                ROVER_HOLD, mavutil.mavlink.MAV_STATE_STANDBY)
        time.sleep(1.0 / hz)


def test_pymavlink_as_a_signing_vehicle_of_the_bridge(keys, signing_bridge):
    _, (key, _), (other, _) = keys
    bridge, port = signing_bridge
    unsigned = v2_connection(f"udpout:127.0.0.1:{port}", 1, 1)
    wrong = v2_connection(f"udpout:127.0.0.1:{port}", 1, 1)
    vehicle = v2_connection(f"udpout:127.0.0.1:{port}", 1, 1)
    try:
        wrong.setup_signing(other, sign_outgoing=True, link_id=3)
        vehicle.setup_signing(key, sign_outgoing=True, link_id=4)
        before = boat_status(bridge)
        assert before["link"]["refused"]["signed"] is True
        assert before["link"]["heartbeat_age_s"] is None

        # Unsigned, then wrongly signed: refused, counted, never heard.
        heartbeats(unsigned, 1.0)
        heartbeats(wrong, 1.0)
        time.sleep(0.5)
        after_bad = boat_status(bridge)
        refused = after_bad["link"]["refused"]
        assert refused["unsigned"] >= 5, refused
        assert refused["bad_signature"] >= 5, refused
        assert after_bad["link"]["heartbeat_age_s"] is None, after_bad

        # Signed with the key: the boat is heard (mode from its HEARTBEAT).
        heartbeats(vehicle, 2.0)
        boat = boat_status(bridge)
        assert boat["link"]["heartbeat_age_s"] is not None, boat
        assert boat["link"]["heartbeat_age_s"] < 2.0, boat
        assert boat["custom_mode"] == ROVER_HOLD and boat["mode"] == "HOLD", boat
        assert boat["link"]["refused"]["bad_signature"] == refused["bad_signature"], boat
        assert boat["link"]["refused"]["unsigned"] == refused["unsigned"], boat

        # The bridge's frames (replies go to every peer heard from): verified with the key,
        # its link id; the other key's connection refuses them all.
        seen = []
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and len(seen) < 3:
            heartbeats(vehicle, 0.5)
            seen += drain(vehicle, 0.5)
        assert seen, "nothing from the bridge in 10 s"
        assert all(m._signed and m._link_id == BRIDGE_LINK_ID for m in seen), seen
        assert vehicle.mav.signing.goodsig_count >= len(seen)
        assert vehicle.mav.signing.badsig_count == 0
        drain(wrong, 0.5)
        assert wrong.mav.signing.goodsig_count == 0
        assert wrong.mav.signing.badsig_count > 0
    finally:
        for c in (unsigned, wrong, vehicle):
            c.close()
