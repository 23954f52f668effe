"""One ground station's view of the firmware, run unchanged against the plant and against real
ArduPilot SITL: what the plant must reproduce (docs/plant-fidelity.md).

Targets (one boat + one copter each, started once per session):

* ``plant``: the plant binary (``SITL_PLANT_BIN``, default ``target/debug/sitl-plant``) with
  one boat and the copter on a free base port, the boats' SCHED_LOOP_RATE at the firmware's
  50 Hz, the GPS fix at 2.5 s (EKF at 8 s), simulated time starting at the first client like
  SITL's.
* ``ardupilot``: ``ardurover`` (motorboat, instance 20, TCP 25760, sysid 1) and
  ``arducopter`` (quad, instance 21, TCP 25770, sysid 2) from ``ARDUPILOT_SITL_DIR`` (with
  ``motorboat.parm`` and ``copter.parm``), each in its own temporary directory, killed at the
  end. Skipped, with the reason, when the variable is unset (``scripts/test.sh`` then lists
  this half as NOT RUN); a failure when it names a directory without those files. Arming is
  possible ~45 s after start there.

Every vehicle connection records everything it receives, so checks can look back at the
start-up (positions before the GPS fix, the origin's arrival). Every wait is bounded.
"""

import os
import shutil
import socket
import subprocess
import tempfile
import time
from pathlib import Path

import pytest

# STATUSTEXT chunks carry their id and sequence in MAVLink 2 only.
os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

mavutil.set_dialect("ardupilotmega")
MAV = mavutil.mavlink

REPO = Path(__file__).resolve().parents[2]
PLANT_BIN = Path(os.environ.get("SITL_PLANT_BIN", REPO / "target" / "debug" / "sitl-plant"))
SITL_DIR = os.environ.get("ARDUPILOT_SITL_DIR")
HOME = "-35.363261,149.165230,584,0"

ROVER_GUIDED, ROVER_HOLD = 15, 4
COPTER_GUIDED = 4
MSG_LOCAL_POSITION_NED = 32
MSG_GLOBAL_POSITION_INT = 33
MSG_GPS_RAW_INT = 24
MSG_EKF_STATUS_REPORT = 193
TOO_FAST_TEXT = "Requested rate for message ID 32 too fast. Increase SCHED_LOOP_RATE"
# Both wait for the EKF to use GPS: the plant ~8 s, the firmware ~45 s.
BOOT_TIMEOUT_S = 120.0


def port_free(port):
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind(("127.0.0.1", port))
            return True
        except OSError:
            return False


def free_base_port():
    for base in range(31000, 60000, 97):
        if port_free(base) and port_free(base + 10):
            return base
    raise RuntimeError("no free pair of ports")


class Vehicle:
    """One MAVLink connection that records every message it receives."""

    def __init__(self, port, name, deadline):
        self.name = name
        self.log = []  # (monotonic s, message)
        last = None
        while True:
            try:
                self.conn = mavutil.mavlink_connection(
                    f"tcp:127.0.0.1:{port}", source_system=255, source_component=190,
                    autoreconnect=False)
                break
            except OSError as e:  # not listening yet
                last = e
                if time.monotonic() > deadline:
                    raise RuntimeError(f"{name}: cannot connect to {port}: {last}")
                time.sleep(0.2)
        hb = self.wait(lambda m: m.get_type() == "HEARTBEAT", 30)
        assert hb is not None, f"{name}: no heartbeat"
        self.sysid = hb.get_srcSystem()

    def recv(self, timeout):
        m = self.conn.recv_match(blocking=True, timeout=max(0.01, timeout))
        if m is not None and m.get_type() != "BAD_DATA":
            self.log.append((time.monotonic(), m))
            return m
        return None

    def wait(self, pred, timeout):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            m = self.recv(deadline - time.monotonic())
            if m is not None and pred(m):
                return m
        return None

    def since(self, start, kind, timeout):
        """The first `kind` message logged from index `start` on, waiting up to `timeout`."""
        for _, m in self.log[start:]:
            if m.get_type() == kind:
                return m
        return self.wait(lambda m: m.get_type() == kind, timeout)

    def pump(self, seconds):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.recv(deadline - time.monotonic())

    def heartbeat(self, timeout=3.0):
        return self.wait(lambda m: m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1,
                         timeout)

    def command(self, cmd, *params, timeout=3.0, settle=0.3):
        """COMMAND_LONG; returns (result or None, STATUSTEXTs seen meanwhile, chunks joined).
        Waits `settle` s after the ACK for the texts that explain it."""
        start = len(self.log)
        p = list(params) + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(self.sysid, 1, cmd, 0, *p)
        ack = self.wait(lambda m: m.get_type() == "COMMAND_ACK" and m.command == cmd, timeout)
        # The texts a refusal explains itself with come with the ACK or right after it.
        self.pump(settle)
        return (None if ack is None else ack.result), texts(self.log[start:])

    def interval(self, msg_id, hz, settle=0.3):
        return self.command(MAV.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / hz, settle=settle)

    def set_mode(self, mode, timeout=15.0):
        """Sets `mode` until a HEARTBEAT confirms it (the firmware can undo it at start-up)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.command(MAV.MAV_CMD_DO_SET_MODE, MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode)
            hb = self.heartbeat()
            if hb is not None and hb.custom_mode == mode:
                return hb
        pytest.fail(f"{self.name}: mode {mode} not confirmed in {timeout} s")

    def armed(self):
        hb = self.heartbeat()
        return hb is not None and bool(hb.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED)

    def arm(self, timeout=40.0):
        """Arms (retrying while refused); returns the monotonic time of the accepting ACK."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            result, _ = self.command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            if result == MAV.MAV_RESULT_ACCEPTED:
                return time.monotonic()
            time.sleep(1.0)
        pytest.fail(f"{self.name}: arming refused for {timeout} s")

    def messages(self, kind):
        return [(t, m) for t, m in self.log if m.get_type() == kind]

    def close(self):
        self.conn.close()


def texts(entries):
    """STATUSTEXTs in order; chunked ones (id != 0) joined by id."""
    out, chunks = [], {}
    for _, m in entries:
        if m.get_type() != "STATUSTEXT":
            continue
        sid = getattr(m, "id", 0)
        if sid:
            if sid not in chunks:
                chunks[sid] = []
                out.append(chunks[sid])
            chunks[sid].append(m.text)
        else:
            out.append(m.text)
    return ["".join(t) if isinstance(t, list) else t for t in out]


class Target:
    def __init__(self, name):
        self.name = name
        self.procs = []
        self.dirs = []
        self.boat = None
        self.copter = None

    def stop(self):
        for v in (self.boat, self.copter):
            if v is not None:
                v.close()
        for p in self.procs:
            p.terminate()
        for p in self.procs:
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=5)
        for d in self.dirs:
            shutil.rmtree(d, ignore_errors=True)


def start_plant(t):
    if not PLANT_BIN.exists():
        pytest.fail(f"{PLANT_BIN} not found: run `cargo build -p sitl-plant` first")
    base = free_base_port()
    t.procs.append(subprocess.Popen(
        [str(PLANT_BIN), "--usvs", "1", "--uav", "--base-port", str(base),
         "--rover-sched-loop-rate", "50", "--gps-fix-after", "2.5", "--wait-for-client"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
    return base, base + 10


def start_ardupilot(t):
    need = ["ardurover", "arducopter", "motorboat.parm", "copter.parm"]
    if not SITL_DIR:
        pytest.skip("ARDUPILOT_SITL_DIR is not set (a directory with ardurover, arducopter, "
                    "motorboat.parm and copter.parm)")
    sitl = Path(SITL_DIR)
    missing = [n for n in need if not (sitl / n).exists()]
    if missing:
        pytest.fail(f"ARDUPILOT_SITL_DIR={SITL_DIR} lacks {', '.join(missing)}")
    ports = (25760, 25770)
    for port in ports:
        if not port_free(port):
            pytest.fail(f"port {port} is taken: is another SITL with instance 20/21 running?")
    for exe, model, parm, port, instance, sysid in [
            ("ardurover", "motorboat", "motorboat.parm", ports[0], 20, 1),
            ("arducopter", "quad", "copter.parm", ports[1], 21, 2)]:
        d = tempfile.mkdtemp(prefix=f"conformance-{exe}-")
        t.dirs.append(d)
        t.procs.append(subprocess.Popen(
            [str(sitl / exe), "--model", model, "--speedup", "1", "--base-port", str(port),
             "--instance", str(instance), "--sysid", str(sysid), "--home", HOME,
             "--defaults", str(sitl / parm)],
            cwd=d, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            stdin=subprocess.DEVNULL))
    return ports


def booted(hb):
    """Booting is over: Rover leaves INITIALISING (16), Copter leaves MAV_STATE_BOOT."""
    if hb.type == MAV.MAV_TYPE_SURFACE_BOAT:
        return hb.custom_mode != 16
    return hb.system_status != MAV.MAV_STATE_BOOT


@pytest.fixture(scope="session", params=["plant", "ardupilot"])
def target(request):
    t = Target(request.param)
    try:
        boat_port, copter_port = (start_plant if t.name == "plant" else start_ardupilot)(t)
        deadline = time.monotonic() + 30
        t.boat = Vehicle(boat_port, f"{t.name} boat", deadline)
        t.copter = Vehicle(copter_port, f"{t.name} copter", deadline)
        vehicles = (t.boat, t.copter)
        # Streams after booting (requests made while it boots may not survive it).
        for v in vehicles:
            hb = v.wait(lambda m: m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1
                        and booted(m), 20)
            assert hb is not None, f"{v.name}: still booting"
        for v in vehicles:
            for msg_id, hz in [(MSG_GLOBAL_POSITION_INT, 5), (MSG_GPS_RAW_INT, 2),
                               (MSG_EKF_STATUS_REPORT, 2)]:
                assert v.interval(msg_id, hz, settle=0)[0] == MAV.MAV_RESULT_ACCEPTED
        # Like a ground station that arms its boats as soon as they can: GUIDED now, armed the
        # moment the EKF uses GPS (the boats' relative_alt depends on it).
        t.boat.set_mode(ROVER_GUIDED)
        # Record the start-up until both EKFs use GPS.
        end = time.monotonic() + BOOT_TIMEOUT_S
        pending = set(vehicles)
        while pending and time.monotonic() < end:
            for v in list(pending):
                v.pump(0.2)
                if any("is using GPS" in s for s in texts(v.log)):
                    pending.discard(v)
                    if v is t.boat:
                        v.arm(timeout=10.0)
        assert not pending, f"EKF not using GPS after {BOOT_TIMEOUT_S} s"
        yield t
    finally:
        t.stop()


def fix_times(v):
    """(last time a no-fix GLOBAL_POSITION_INT was seen, first time a position was)."""
    pos = v.messages("GLOBAL_POSITION_INT")
    zero = [t for t, m in pos if m.lat == 0 and m.lon == 0]
    real = [t for t, m in pos if m.lat != 0 or m.lon != 0]
    return zero, real


def test_no_fix_global_position_is_zero_until_the_fix(target):
    for v in (target.boat, target.copter):
        zero, real = fix_times(v)
        assert zero, f"{v.name}: GLOBAL_POSITION_INT is sent before the fix, with lat = lon = 0"
        assert real, f"{v.name}: a position after the fix"
        assert max(zero) < min(real), f"{v.name}: no zero position after the fix"
        for t, m in v.messages("GPS_RAW_INT"):
            if t < max(zero):
                assert m.fix_type < MAV.GPS_FIX_TYPE_3D_FIX, f"{v.name}: no fix yet"
        last = v.messages("GPS_RAW_INT")[-1][1]
        assert last.fix_type >= MAV.GPS_FIX_TYPE_3D_FIX


def test_ekf_reports_no_horizontal_position_before_the_fix(target):
    for v in (target.boat, target.copter):
        zero, _ = fix_times(v)
        for t, m in v.messages("EKF_STATUS_REPORT"):
            if t < max(zero):
                assert not m.flags & MAV.EKF_POS_HORIZ_ABS, f"{v.name}: {m.flags}"
        # Once the EKF uses GPS, the next reports carry the position bits.
        ok = v.wait(lambda m: m.get_type() == "EKF_STATUS_REPORT"
                    and m.flags & MAV.EKF_POS_HORIZ_ABS, 10)
        assert ok is not None, f"{v.name}: EKF_STATUS_REPORT with a horizontal position"


def test_too_fast_stream_is_refused_with_the_reason(target):
    result, said = target.boat.interval(MSG_LOCAL_POSITION_NED, 100)
    assert result == MAV.MAV_RESULT_DENIED
    assert TOO_FAST_TEXT in said, said


def test_local_position_stream_measured_at_25_hz(target):
    boat = target.boat
    result, _ = boat.interval(MSG_LOCAL_POSITION_NED, 25)
    assert result == MAV.MAV_RESULT_ACCEPTED
    boat.pump(1.0)
    start = len(boat.log)
    boat.pump(4.0)
    stamps = [m.time_boot_ms for _, m in boat.log[start:]
              if m.get_type() == "LOCAL_POSITION_NED"]
    assert len(stamps) > 10, "LOCAL_POSITION_NED streamed"
    span_s = (stamps[-1] - stamps[0]) / 1000.0
    rate = (len(stamps) - 1) / span_s
    assert 22.0 <= rate <= 28.0, f"{rate:.1f} Hz"


def test_guided_and_armed_confirmed_from_heartbeat(target):
    for v, guided in ((target.boat, ROVER_GUIDED), (target.copter, COPTER_GUIDED)):
        v.set_mode(guided)
        v.arm()
        hb = v.heartbeat()
        assert hb is not None and hb.custom_mode == guided
        assert hb.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED, f"{v.name}: armed"


def test_copter_disarms_itself_without_takeoff(target):
    copter = target.copter
    copter.set_mode(COPTER_GUIDED)
    if not copter.armed():
        copter.arm()
    # Armed when the last accepting ARM_DISARM ACK came.
    armed_at = max(t for t, m in copter.messages("COMMAND_ACK")
                   if m.command == MAV.MAV_CMD_COMPONENT_ARM_DISARM
                   and m.result == MAV.MAV_RESULT_ACCEPTED)
    start = len(copter.log)
    hb = copter.wait(lambda m: m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1
                     and not m.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED, 25)
    assert hb is not None, "disarmed by itself"
    delay = time.monotonic() - armed_at
    assert 5.0 <= delay <= 16.0, f"after {delay:.1f} s (DISARM_DELAY 10)"
    assert "Disarming motors" in texts(copter.log[start:])


def test_takeoff_climbs(target):
    copter = target.copter
    copter.set_mode(COPTER_GUIDED)
    copter.arm()
    result, said = copter.command(MAV.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5)
    assert result == MAV.MAV_RESULT_ACCEPTED, said
    up = copter.wait(lambda m: m.get_type() == "GLOBAL_POSITION_INT"
                     and m.relative_alt > 4000, 25)
    assert up is not None, "climbed above 4 m"
    assert copter.armed(), "still armed in the air"
    copter.set_mode(9)  # LAND: leave it coming down


def test_gps_global_origin_comes_after_the_fix(target):
    for v in (target.boat, target.copter):
        _, real = fix_times(v)
        origins = [t for t, _ in v.messages("GPS_GLOBAL_ORIGIN")]
        assert origins, f"{v.name}: GPS_GLOBAL_ORIGIN sent"
        assert min(origins) > min(real), f"{v.name}: origin only after the fix"


def test_boat_relative_alt_reads_the_home_altitude(target):
    """Armed within seconds of its EKF using GPS (the fixture does), a boat keeps the home it
    took while its altitude read about 0: relative_alt reads the home's 584 m."""
    boat = target.boat
    assert boat.armed(), "armed since its EKF used GPS"
    pos = boat.wait(lambda m: m.get_type() == "GLOBAL_POSITION_INT", 5)
    assert pos is not None
    assert abs(pos.alt - 584000) < 5000, pos.alt
    assert abs(pos.relative_alt - 584000) < 5000, f"relative_alt {pos.relative_alt} mm"
    start = len(boat.log)
    result, _ = boat.command(MAV.MAV_CMD_REQUEST_MESSAGE, 242)
    assert result == MAV.MAV_RESULT_ACCEPTED
    home = boat.since(start, "HOME_POSITION", 3)
    assert home is not None and abs(home.altitude) < 5000, home


def test_rover_hold_stays_armed(target):
    boat = target.boat
    if not boat.armed():
        boat.set_mode(ROVER_GUIDED)
        boat.arm()
    boat.set_mode(ROVER_HOLD)
    boat.pump(3.0)
    hb = boat.heartbeat()
    assert hb is not None and hb.custom_mode == ROVER_HOLD
    assert hb.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED, "HOLD keeps it armed"


def test_mav_sysid_is_readable(target):
    for v in (target.boat, target.copter):
        v.conn.mav.param_request_read_send(v.sysid, 1, b"MAV_SYSID", -1)
        p = v.wait(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == "MAV_SYSID", 5)
        assert p is not None, f"{v.name}: MAV_SYSID answered"
        assert int(p.param_value) == v.sysid
