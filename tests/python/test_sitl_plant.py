"""sitl-plant against pymavlink, as a ground station written for ArduPilot SITL would use it.

Starts the plant binary (``SITL_PLANT_BIN``, default ``target/debug/sitl-plant``; build it
first with ``cargo build -p sitl-plant``) on a free base port, connects to one boat and to the
copter on their TCP ports, waits for the heartbeat, requests LOCAL_POSITION_NED with
MAV_CMD_SET_MESSAGE_INTERVAL, sets GUIDED and arms (retrying while refused: the plant, like
ArduPilot, refuses until its position estimate is ready) and confirms the mode from the
heartbeat (a mode set in the first second is undone by the start-up mode, as on ArduPilot),
takes off (copter), streams velocity
setpoints at 10 Hz and checks that the position moves the commanded way. The plant is killed
at the end whatever happens.
"""

import os
import random
import socket
import time

import pytest
from pymavlink import mavutil

from plant_proc import running_plant

USVS = 2
READY_AFTER_S = 3.0
GUIDED_ROVER = 15
GUIDED_COPTER = 4
MASK_VELOCITY = 0x0DC7  # velocity only (position, acceleration, yaw and yaw rate ignored)


def ports_free(base, count):
    for i in range(count):
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            try:
                s.bind(("127.0.0.1", base + 10 * i))
            except OSError:
                return False
    return True


def free_base_port(count):
    rng = random.Random(os.getpid())
    for _ in range(200):
        base = rng.randrange(20000, 60000)
        if ports_free(base, count):
            return base
    raise RuntimeError("no free block of ports")


@pytest.fixture(scope="module")
def plant():
    count = USVS + 1
    base = free_base_port(count)
    ports = [base + 10 * i for i in range(count)]
    args = ["--usvs", str(USVS), "--uav", "--base-port", str(base),
            "--ready-after", str(READY_AFTER_S)]
    try:
        with running_plant(args, ports[-1]):
            yield ports
    except RuntimeError as e:
        pytest.fail(str(e))


def connect(port):
    conn = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=255,
                                      source_component=190, autoreconnect=False)
    hb = conn.wait_heartbeat(timeout=10)
    assert hb is not None, "no heartbeat"
    return conn, hb


def command(conn, cmd, *params, timeout=2.0):
    """COMMAND_LONG; returns the COMMAND_ACK result (None on time-out)."""
    p = list(params) + [0.0] * (7 - len(params))
    conn.mav.command_long_send(conn.target_system, conn.target_component, cmd, 0, *p)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        m = conn.recv_match(type="COMMAND_ACK", blocking=True,
                            timeout=max(0.05, deadline - time.monotonic()))
        if m is not None and m.command == cmd:
            return m.result
    return None


def retry(conn, what, cmd, *params, timeout=30.0):
    """Retries a command while it is refused (like a GCS waiting for the EKF)."""
    deadline = time.monotonic() + timeout
    refusals = 0
    while time.monotonic() < deadline:
        result = command(conn, cmd, *params)
        if result == mavutil.mavlink.MAV_RESULT_ACCEPTED:
            return refusals
        refusals += 1
        time.sleep(0.5)
    pytest.fail(f"{what} still refused after {timeout} s")


def confirm_mode(conn, mode, timeout=10.0):
    """Sets `mode` until a HEARTBEAT shows it: like ArduPilot, the plant applies its start-up
    mode about a second after start, undoing a mode set before."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        command(conn, mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, mode)
        hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=3)
        if hb is not None and hb.custom_mode == mode:
            return
    pytest.fail(f"mode {mode} not confirmed by a HEARTBEAT in {timeout} s")


def request_local_position(conn, hz=10):
    result = command(conn, mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 32, 1e6 / hz)
    assert result == mavutil.mavlink.MAV_RESULT_ACCEPTED


def local_position(conn, timeout=3.0):
    """The freshest LOCAL_POSITION_NED within a short window."""
    m = conn.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=timeout)
    assert m is not None, "no LOCAL_POSITION_NED"
    while True:
        newer = conn.recv_match(type="LOCAL_POSITION_NED", blocking=False)
        if newer is None:
            return m
        m = newer


def stream_velocity(conn, vx, vy, vz, seconds, hz=10):
    for _ in range(int(seconds * hz)):
        conn.mav.set_position_target_local_ned_send(
            0, conn.target_system, conn.target_component,
            mavutil.mavlink.MAV_FRAME_LOCAL_NED, MASK_VELOCITY,
            0, 0, 0, vx, vy, vz, 0, 0, 0, 0, 0)
        time.sleep(1.0 / hz)
        # Keep the receive buffer short.
        while conn.recv_match(blocking=False) is not None:
            pass


def test_boat_guided_velocity_moves_it_the_commanded_way(plant):
    conn, hb = connect(plant[0])
    try:
        assert hb.type == mavutil.mavlink.MAV_TYPE_SURFACE_BOAT
        assert hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        assert conn.target_system == 1
        request_local_position(conn)
        retry(conn, "GUIDED", mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, GUIDED_ROVER)
        retry(conn, "arming", mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        confirm_mode(conn, GUIDED_ROVER)
        start = local_position(conn)
        stream_velocity(conn, 0.0, 1.0, 0.0, seconds=8)  # 1 m/s east
        end = local_position(conn)
        moved_east = end.y - start.y
        moved_north = end.x - start.x
        assert moved_east > 3.0, f"east {moved_east:.2f} m"
        assert abs(moved_north) < 0.5 * moved_east, f"north {moved_north:.2f} m"
    finally:
        conn.close()


def test_copter_takes_off_and_flies_the_commanded_way(plant):
    conn, hb = connect(plant[-1])
    try:
        assert hb.type == mavutil.mavlink.MAV_TYPE_QUADROTOR
        assert conn.target_system == USVS + 1
        request_local_position(conn)
        retry(conn, "GUIDED", mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, GUIDED_COPTER)
        retry(conn, "arming", mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        result = command(conn, mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5.0)
        assert result == mavutil.mavlink.MAV_RESULT_ACCEPTED
        deadline = time.monotonic() + 15
        while True:
            pos = local_position(conn)
            if pos.z < -4.5:
                break
            assert time.monotonic() < deadline, f"still at z = {pos.z:.2f} after takeoff"
        start = local_position(conn)
        stream_velocity(conn, 1.5, 0.0, 0.0, seconds=5)  # 1.5 m/s north, level
        end = local_position(conn)
        moved_north = end.x - start.x
        assert moved_north > 4.0, f"north {moved_north:.2f} m"
        assert abs(end.y - start.y) < 1.0
        assert abs(end.z - start.z) < 1.0, f"altitude held: {start.z:.2f} -> {end.z:.2f}"
    finally:
        conn.close()
