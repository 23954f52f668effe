#!/usr/bin/env python3
"""Baseline: ArduPilot's own FOLLOW mode on real ArduPilot SITL.

Starts 4 Rover motorboats (sysid 1-4) and 1 Copter quad (sysid 5) as child processes
(instances 30-34, TCP base ports 35760 + 10 i, 127.0.0.1 only), drives boat 1 (the leader)
on a clockwise circle of radius 10 m at 0.5 m/s in GUIDED, puts boats 2-4 and the copter in
FOLLOW (FOLL_SYSID 1) while this script forwards every GLOBAL_POSITION_INT and HEARTBEAT of
boat 1 unchanged to the others, and measures the formation errors from each vehicle's own
GLOBAL_POSITION_INT.

    .venv/bin/python scripts/follow_baseline.py [--sitl-dir DIR] [--window 120] [--late 180]
                                                [--out FILE.json]

The SITL directory is --sitl-dir or ARDUPILOT_SITL_DIR (ardurover, arducopter,
motorboat.parm, copter.parm); without one the script stops with an error. The windows are
those of docs/results.md, "How the windows are measured": A is the --window s from the
moment the hold is confirmed, B as long, from --late s after A ends.

Every wait is bounded; the whole run ends by itself (--max-runtime, default 690 s), and the
SITL children are killed in a `finally`.
"""

import argparse
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

HOME = "-35.363261,149.165230,584,0"
HOME_LAT, HOME_LON = -35.363261, 149.165230
FIRST_INSTANCE = 30
BASE_PORT = 35760
M_PER_E7 = 0.011131884502  # metres per 1e-7 degree of latitude

# follower offsets (north, east) from the leader, metres
BOAT_OFFSETS = {1: (0.0, 0.0), 2: (3.0, 0.0), 3: (-3.0, 0.0), 4: (0.0, 3.0)}
COPTER = 5
COPTER_ALT = 10.0
CENTROID_OFS = tuple(sum(o[k] for o in BOAT_OFFSETS.values()) / 4.0 for k in (0, 1))  # (0, 0.75)

# circle of the leader: centre = leader's EKF origin; p(t) = R (cos wt, sin wt) (north, east):
# starts 10 m north of the centre and turns north -> east -> south -> west (clockwise from above)
RADIUS = 10.0
OMEGA = 0.05
K_POS = 0.5
V_CAP = 1.5

ROVER_GUIDED, ROVER_FOLLOW, ROVER_HOLD = 15, 6, 4
COPTER_GUIDED, COPTER_FOLLOW, COPTER_LAND = 4, 23, 9

T0 = time.monotonic()


def now():
    return time.monotonic() - T0


def log(text):
    print(f"[{now():7.1f}] {text}", flush=True)


class Vehicle:
    def __init__(self, sysid, port, is_copter):
        self.sysid = sysid
        self.port = port
        self.is_copter = is_copter
        self.conn = None
        self.mode = None
        self.armed = False
        self.hb_time = None
        self.gpi = None          # last GLOBAL_POSITION_INT with a fix
        self.gpi_time = None
        self.gpi_count = 0
        self.lpn = None          # LOCAL_POSITION_NED
        self.lpn_time = None
        self.origin = None       # GPS_GLOBAL_ORIGIN
        self.params = {}
        self.acks = {}
        self.statustexts = []

    @property
    def name(self):
        return "copter" if self.is_copter else f"boat{self.sysid}"


class Rig:
    def __init__(self, args):
        self.args = args
        self.procs = []
        self.dirs = []
        self.logs = []
        self.vehicles = {}
        self.events = []
        self.last_hb = 0.0
        self.last_proc_check = 0.0
        self.forwarded = 0
        # leader driving
        self.drive_t0 = None
        self.last_sp = 0.0
        self.sp_count = 0
        self.leader_radius_err = []
        # measurement
        self.ref_point = None    # (lat_e7, lon_e7)
        self.sampling = False
        self.last_sample = 0.0
        self.samples = []        # (t, e2, e3, e4, copter_h, copter_alt, copter_vs_own_target)
        self.sample_gaps = 0
        self.watch_modes = {}

    # ---------- processes ----------
    def start(self):
        d = self.args.sitl_dir
        for i in range(5):
            sysid = i + 1
            copter = sysid == COPTER
            exe = os.path.join(d, "arducopter" if copter else "ardurover")
            parm = os.path.join(d, "copter.parm" if copter else "motorboat.parm")
            model = "quad" if copter else "motorboat"
            port = BASE_PORT + 10 * i
            wd = tempfile.mkdtemp(prefix=f"follow-baseline-{i}-")
            self.dirs.append(wd)
            lf = open(os.path.join(wd, "sitl.log"), "w")
            self.logs.append(lf)
            cmd = [exe, "--model", model, "--speedup", "1", "--base-port", str(port),
                   "--instance", str(FIRST_INSTANCE + i), "--sysid", str(sysid),
                   "--home", HOME, "--defaults", parm]
            p = subprocess.Popen(cmd, cwd=wd, stdout=lf, stderr=subprocess.STDOUT,
                                 stdin=subprocess.DEVNULL)
            self.procs.append(p)
            self.vehicles[sysid] = Vehicle(sysid, port, copter)
            log(f"started {os.path.basename(exe)} sysid {sysid} instance {FIRST_INSTANCE + i} "
                f"port {port} pid {p.pid} in {wd}")

    def stop(self):
        for v in self.vehicles.values():
            try:
                if v.conn is not None:
                    v.conn.close()
            except Exception:
                pass
        for p in self.procs:
            if p.poll() is None:
                p.terminate()
        end = time.monotonic() + 5
        for p in self.procs:
            try:
                p.wait(timeout=max(0.1, end - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                try:
                    p.wait(timeout=3)
                except subprocess.TimeoutExpired:
                    pass
        for lf in self.logs:
            try:
                lf.close()
            except Exception:
                pass
        if not self.args.keep:
            for wd in self.dirs:
                shutil.rmtree(wd, ignore_errors=True)
        log("SITL instances stopped")

    def connect(self, timeout=30.0):
        end = time.monotonic() + timeout
        for v in self.vehicles.values():
            while True:
                try:
                    v.conn = mavutil.mavlink_connection(
                        f"tcp:127.0.0.1:{v.port}", source_system=255, source_component=190,
                        retries=1, autoreconnect=False)
                    break
                except Exception as e:  # port not listening yet
                    if time.monotonic() > end:
                        raise RuntimeError(f"cannot connect to {v.name} on {v.port}: {e}")
                    time.sleep(0.5)
            log(f"connected to {v.name} on 127.0.0.1:{v.port}")

    # ---------- MAVLink helpers ----------
    def send_cmd(self, v, cmd, p1=0, p2=0, p3=0, p4=0, p5=0, p6=0, p7=0):
        v.acks.pop(cmd, None)
        v.conn.mav.command_long_send(v.sysid, 1, cmd, 0, p1, p2, p3, p4, p5, p6, p7)

    def request_intervals(self, v):
        self.send_cmd(v, mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 33, 100000)
        if v.sysid == 1:
            self.send_cmd(v, mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 32, 100000)

    def pump(self, duration=0.0):
        """Read all links, forward the leader's messages, heartbeats, leader setpoints,
        sampling. Returns after about `duration` seconds (at least one pass)."""
        end = time.monotonic() + duration
        while True:
            busy = False
            for v in self.vehicles.values():
                for _ in range(200):
                    try:
                        m = v.conn.recv_msg()
                    except Exception as e:
                        self.event(f"{v.name} link read error {e}")
                        m = None
                    if m is None:
                        break
                    busy = True
                    self.handle(v, m)
            t = time.monotonic()
            if t - self.last_hb >= 1.0:
                self.last_hb = t
                for v in self.vehicles.values():
                    v.conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS,
                                              mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            if self.drive_t0 is not None and t - self.last_sp >= 0.05:
                self.last_sp = t
                self.leader_setpoint()
            if self.sampling and t - self.last_sample >= 0.1:
                self.last_sample = t
                self.sample()
            if t - self.last_proc_check >= 1.0:
                self.last_proc_check = t
                dead = [f"sysid {i + 1} (rc {p.returncode})" for i, p in enumerate(self.procs)
                        if p.poll() is not None]
                if dead:
                    raise RuntimeError("SITL instance(s) exited: " + ", ".join(dead))
            if time.monotonic() >= end:
                return
            if not busy:
                time.sleep(0.003)

    def handle(self, v, m):
        mt = m.get_type()
        src = m.get_srcSystem()
        if mt == "BAD_DATA":
            return
        if src != v.sysid:
            return
        if v.sysid == 1 and mt in ("GLOBAL_POSITION_INT", "HEARTBEAT"):
            buf = m.get_msgbuf()
            for f in self.vehicles.values():
                if f.sysid != 1:
                    try:
                        f.conn.write(buf)
                    except OSError as e:
                        self.event(f"forward to {f.name} failed: {e}")
            self.forwarded += 1
        if mt == "HEARTBEAT":
            if m.get_srcComponent() != 1:
                return
            v.mode = m.custom_mode
            v.armed = bool(m.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            v.hb_time = time.monotonic()
            want = self.watch_modes.get(v.sysid)
            if want is not None and (v.mode != want or not v.armed):
                self.event(f"{v.name} left mode {want}: mode {v.mode} armed {v.armed}")
                self.watch_modes.pop(v.sysid, None)
        elif mt == "GLOBAL_POSITION_INT":
            if m.lat == 0 and m.lon == 0:
                return
            v.gpi = m
            v.gpi_time = time.monotonic()
            v.gpi_count += 1
        elif mt == "LOCAL_POSITION_NED":
            v.lpn = m
            v.lpn_time = time.monotonic()
        elif mt == "GPS_GLOBAL_ORIGIN":
            v.origin = (m.latitude, m.longitude, m.altitude)
        elif mt == "PARAM_VALUE":
            pid = m.param_id if isinstance(m.param_id, str) else m.param_id.decode()
            v.params[pid.rstrip("\x00")] = m.param_value
        elif mt == "COMMAND_ACK":
            v.acks[m.command] = m.result
        elif mt == "STATUSTEXT":
            text = m.text if isinstance(m.text, str) else m.text.decode(errors="replace")
            v.statustexts.append((round(now(), 1), text))
            if len(v.statustexts) > 400:
                del v.statustexts[:100]
            log(f"{v.name}: {text}")

    def event(self, text):
        self.events.append((round(now(), 1), text))
        log("EVENT " + text)

    def wait_until(self, cond, timeout, what):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if cond():
                return True
            self.pump(0.05)
        log(f"timed out ({timeout:.0f} s) waiting for {what}")
        return False

    def set_param(self, v, name, value, timeout=8.0):
        for attempt in range(4):
            v.params.pop(name, None)
            v.conn.mav.param_set_send(v.sysid, 1, name.encode(), float(value),
                                      mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
            if self.wait_until(lambda: name in v.params, timeout / 4, f"{v.name} {name}"):
                if abs(v.params[name] - value) < 1e-3:
                    return True
                log(f"{v.name} {name} reads {v.params[name]} (wanted {value}); retrying")
        self.event(f"{v.name}: could not set {name} = {value}")
        return False

    def set_mode(self, v, mode, timeout=10.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.send_cmd(v, mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, mode)
            if self.wait_until(lambda: v.mode == mode, 1.5, f"{v.name} mode {mode}"):
                return True
        self.event(f"{v.name}: mode {mode} not confirmed (mode {v.mode})")
        return False

    def arm(self, vs, timeout):
        """Arm all of vs, retrying with back-off; returns True if all armed."""
        end = time.monotonic() + timeout
        delay = {v.sysid: 2.0 for v in vs}
        next_try = {v.sysid: 0.0 for v in vs}
        while time.monotonic() < end:
            pending = [v for v in vs if not v.armed]
            if not pending:
                return True
            t = time.monotonic()
            for v in pending:
                if t >= next_try[v.sysid]:
                    self.send_cmd(v, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
                    next_try[v.sysid] = t + delay[v.sysid]
                    delay[v.sysid] = min(delay[v.sysid] * 1.5, 6.0)
            self.pump(0.1)
        self.event("arming timed out: " + ", ".join(v.name for v in vs if not v.armed))
        return all(v.armed for v in vs)

    # ---------- geometry ----------
    def ne(self, gpi):
        lat0, lon0 = self.ref_point
        n = (gpi.lat - lat0) * M_PER_E7
        e = (gpi.lon - lon0) * M_PER_E7 * math.cos(math.radians(lat0 * 1e-7))
        return n, e

    def leader_ne_local(self):
        """Leader position in its EKF frame (north, east) relative to its origin."""
        v = self.vehicles[1]
        t = time.monotonic()
        if v.lpn is not None and t - v.lpn_time < 0.5:
            return v.lpn.x, v.lpn.y
        if v.gpi is not None and t - v.gpi_time < 0.5 and self.ref_point is not None:
            return self.ne(v.gpi)
        return None

    def leader_setpoint(self):
        v = self.vehicles[1]
        p = self.leader_ne_local()
        if p is None:
            return
        tau = time.monotonic() - self.drive_t0
        th = OMEGA * tau
        rn, re = RADIUS * math.cos(th), RADIUS * math.sin(th)
        vn, ve = -RADIUS * OMEGA * math.sin(th), RADIUS * OMEGA * math.cos(th)
        cn = vn + K_POS * (rn - p[0])
        ce = ve + K_POS * (re - p[1])
        s = math.hypot(cn, ce)
        if s > V_CAP:
            cn, ce = cn * V_CAP / s, ce * V_CAP / s
        v.conn.mav.set_position_target_local_ned_send(
            int((time.monotonic() - T0) * 1000) & 0xFFFFFFFF, v.sysid, 1,
            mavutil.mavlink.MAV_FRAME_LOCAL_NED, 0x0DC7,
            0, 0, 0, cn, ce, 0, 0, 0, 0, 0, 0)
        self.sp_count += 1
        if self.sampling:
            self.leader_radius_err.append(math.hypot(p[0], p[1]) - RADIUS)

    def sample(self):
        t = time.monotonic()
        vs = self.vehicles
        if any(vs[s].gpi is None or t - vs[s].gpi_time > 0.5 for s in vs):
            self.sample_gaps += 1
            return
        pos = {s: self.ne(vs[s].gpi) for s in vs}
        p1 = pos[1]
        errs = []
        for s in (2, 3, 4):
            o = BOAT_OFFSETS[s]
            errs.append(math.hypot(pos[s][0] - (p1[0] + o[0]), pos[s][1] - (p1[1] + o[1])))
        cn = sum(pos[s][0] for s in (1, 2, 3, 4)) / 4.0
        ce = sum(pos[s][1] for s in (1, 2, 3, 4)) / 4.0
        pu = pos[COPTER]
        ch = math.hypot(pu[0] - cn, pu[1] - ce)
        ca = vs[COPTER].gpi.relative_alt / 1000.0 - COPTER_ALT
        # the copter's own FOLLOW target: leader + (0, 0.75)
        cown = math.hypot(pu[0] - (p1[0] + CENTROID_OFS[0]), pu[1] - (p1[1] + CENTROID_OFS[1]))
        b_alt = vs[1].gpi.alt / 1000.0
        u_alt = vs[COPTER].gpi.alt / 1000.0
        self.samples.append((now(), errs[0], errs[1], errs[2], ch, ca, cown,
                             b_alt, u_alt, u_alt - b_alt - COPTER_ALT))


def stats(values):
    if not values:
        return None
    return {"rms": round(math.sqrt(sum(x * x for x in values) / len(values)), 3),
            "max": round(max(abs(x) for x in values), 3),
            "mean": round(sum(values) / len(values), 3),
            "n": len(values)}


def window_stats(samples, t_from, t_to):
    sel = [s for s in samples if t_from <= s[0] < t_to]
    if not sel:
        return None
    keys = ["boat2", "boat3", "boat4", "copter_horizontal", "copter_altitude",
            "copter_vs_leader_plus_offset", None, None, "copter_alt_amsl_minus_boat1_minus_10"]
    out = {k: stats([s[i + 1] for s in sel]) for i, k in enumerate(keys) if k}
    out["boat1_alt_amsl_m"] = {"first": round(sel[0][7], 3), "last": round(sel[-1][7], 3)}
    out["copter_alt_amsl_m"] = {"first": round(sel[0][8], 3), "last": round(sel[-1][8], 3)}
    out["from_s"] = round(t_from, 1)
    out["to_s"] = round(t_to, 1)
    out["duration_s"] = round(sel[-1][0] - sel[0][0], 1)
    return out


def run(rig, args, result):
    deadline = time.monotonic() + args.max_runtime
    rig.start()
    rig.connect()
    vs = rig.vehicles
    leader = vs[1]
    followers = [vs[2], vs[3], vs[4]]
    copter = vs[COPTER]
    for v in vs.values():
        rig.request_intervals(v)
    rig.pump(2.0)

    # wait for a GPS fix on every vehicle; requests sent before the firmware is ready are
    # lost, so ask again every 5 s for the streams not yet seen
    fix_end = time.monotonic() + 90
    while time.monotonic() < fix_end:
        missing = [v for v in vs.values() if v.gpi is None]
        if not missing:
            break
        for v in missing:
            rig.request_intervals(v)
        rig.pump(5.0)
    if any(v.gpi is None for v in vs.values()):
        rig.event("no GLOBAL_POSITION_INT with a fix from: " +
                  ", ".join(v.name for v in vs.values() if v.gpi is None))
    # mission origin: the leader's EKF origin
    for _ in range(10):
        rig.send_cmd(leader, mavutil.mavlink.MAV_CMD_REQUEST_MESSAGE, 49)
        if rig.wait_until(lambda: leader.origin is not None, 2, "GPS_GLOBAL_ORIGIN"):
            break
    if leader.origin is not None:
        rig.ref_point = (leader.origin[0], leader.origin[1])
        log(f"leader EKF origin {leader.origin}")
    else:
        rig.ref_point = (round(HOME_LAT * 1e7), round(HOME_LON * 1e7))
        rig.event("no GPS_GLOBAL_ORIGIN from the leader; using the --home point")
    result["origin"] = {"lat_e7": rig.ref_point[0], "lon_e7": rig.ref_point[1],
                        "alt_mm": leader.origin[2] if leader.origin else None}
    for v in vs.values():  # re-ask, in case an early request was lost
        rig.request_intervals(v)

    # FOLL_* parameters on the followers
    params = {}
    for v in followers + [copter]:
        if v.is_copter:
            ofs = (CENTROID_OFS[0], CENTROID_OFS[1], -COPTER_ALT)
        else:
            ofs = (BOAT_OFFSETS[v.sysid][0], BOAT_OFFSETS[v.sysid][1], 0.0)
        plist = [("FOLL_ENABLE", 1), ("FOLL_SYSID", 1), ("FOLL_OFS_TYPE", 0),
                 ("FOLL_OFS_X", ofs[0]), ("FOLL_OFS_Y", ofs[1]), ("FOLL_OFS_Z", ofs[2]),
                 ("FOLL_DIST_MAX", 100)]
        if v.is_copter:
            # boats' relative_alt reads ~ +584 m: follow the absolute altitude instead
            plist.append(("FOLL_ALT_TYPE", 0))
        params[v.name] = {}
        for name, value in plist:
            ok = rig.set_param(v, name, value)
            params[v.name][name] = value if ok else f"FAILED ({value})"
    result["params"] = params

    # modes and arming: boats GUIDED, copter GUIDED
    for v in [leader] + followers:
        rig.set_mode(v, ROVER_GUIDED)
    rig.set_mode(copter, COPTER_GUIDED)
    t_arm0 = now()
    boats_ok = rig.arm([leader] + followers, timeout=min(120, deadline - time.monotonic()))
    if not boats_ok:
        raise RuntimeError("boats did not arm")
    result["timeline"]["boats_armed_s"] = round(now(), 1)
    log(f"boats armed ({now() - t_arm0:.0f} s of retries)")
    # re-check the modes (a start-up mode may have undone them)
    for v in [leader] + followers:
        if v.mode != ROVER_GUIDED:
            rig.set_mode(v, ROVER_GUIDED)
    rig.drive_t0 = time.monotonic()
    result["timeline"]["leader_drive_start_s"] = round(now(), 1)
    log("leader driving the circle")

    # the copter follows the boat's absolute altitude (FOLL_ALT_TYPE 0, FOLL_OFS_Z -10):
    # record the boat's altitude against the copter's home (both EKFs use GPS once armed)
    if leader.gpi is not None and copter.gpi is not None:
        boat_amsl = leader.gpi.alt / 1000.0
        copter_home_amsl = (copter.gpi.alt - copter.gpi.relative_alt) / 1000.0
        result["alt_check"] = {"boat1_alt_amsl_m": boat_amsl,
                               "boat1_relative_alt_m": leader.gpi.relative_alt / 1000.0,
                               "copter_home_amsl_m": copter_home_amsl}
        log(f"boat1 alt {boat_amsl:.2f} m AMSL, copter home {copter_home_amsl:.2f} m AMSL")
        if abs(boat_amsl - copter_home_amsl) > 3.0:
            rig.event("boat1 altitude differs from the copter's home by more than 3 m")

    # copter: GUIDED, arm, takeoff to 10 m
    took_off = False
    for attempt in range(3):
        if copter.mode != COPTER_GUIDED:
            rig.set_mode(copter, COPTER_GUIDED)
        if not rig.arm([copter], timeout=min(60, deadline - time.monotonic())):
            continue
        rig.send_cmd(copter, mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, COPTER_ALT)
        rig.wait_until(lambda: mavutil.mavlink.MAV_CMD_NAV_TAKEOFF in copter.acks, 3,
                       "takeoff ack")
        log(f"takeoff ack {copter.acks.get(mavutil.mavlink.MAV_CMD_NAV_TAKEOFF)}")
        if rig.wait_until(lambda: copter.gpi is not None and
                          copter.gpi.relative_alt / 1000.0 > COPTER_ALT - 0.5, 40,
                          "copter at 10 m"):
            took_off = True
            break
    if not took_off:
        raise RuntimeError("copter did not take off")
    result["timeline"]["copter_at_altitude_s"] = round(now(), 1)
    rig.pump(2.0)

    # FOLLOW
    t_follow = now()
    result["timeline"]["follow_switch_s"] = round(t_follow, 1)
    for v in followers:
        rig.set_mode(v, ROVER_FOLLOW)
    rig.set_mode(copter, COPTER_FOLLOW)
    for v in followers:
        rig.watch_modes[v.sysid] = ROVER_FOLLOW
    rig.watch_modes[copter.sysid] = COPTER_FOLLOW
    result["timeline"]["follow_confirmed_s"] = round(now(), 1)
    log("followers and copter in FOLLOW")
    rig.sampling = True

    # held: every follower < 1 m, copter < 1 m horizontally and < 0.5 m in altitude, 10 s
    held_since = None
    t_held = None
    h_since = None
    t_held_h = None
    hold_deadline = time.monotonic() + args.hold_timeout
    last_print = 0.0
    n_seen = 0
    while time.monotonic() < hold_deadline and time.monotonic() < deadline:
        rig.pump(0.1)
        for s in rig.samples[n_seen:]:
            ok_h = max(s[1], s[2], s[3]) < 1.0 and s[4] < 1.0
            ok = ok_h and abs(s[5]) < 0.5
            if ok_h and h_since is None:
                h_since = s[0]
            elif not ok_h:
                h_since = None
            if h_since is not None and t_held_h is None and s[0] - h_since >= 10.0:
                t_held_h = s[0]
                result["held_horizontally"] = {
                    "entered_s_after_follow": round(h_since - t_follow, 1),
                    "confirmed_s_after_follow": round(t_held_h - t_follow, 1)}
                log(f"held horizontally (altitude ignored): entered {h_since - t_follow:.1f} s")
            if ok and held_since is None:
                held_since = s[0]
            elif not ok:
                held_since = None
            if held_since is not None and s[0] - held_since >= 10.0:
                t_held = s[0]
                break
        n_seen = len(rig.samples)
        if t_held is not None:
            break
        if rig.samples and time.monotonic() - last_print > 5:
            last_print = time.monotonic()
            s = rig.samples[-1]
            log("errors b2 %.2f b3 %.2f b4 %.2f copter h %.2f alt %+.2f; "
                "boat1 alt %.2f copter alt %.2f AMSL" % (s[1:6] + s[7:9]))
    if t_held is None:
        rig.event(f"formation not held within {args.hold_timeout:.0f} s; windows start anyway")
        t_a = now()
    else:
        t_a = t_held
        result["held"] = {"entered_s_after_follow": round(held_since - t_follow, 1),
                          "confirmed_s_after_follow": round(t_held - t_follow, 1)}
        log(f"held: entered {held_since - t_follow:.1f} s after FOLLOW, "
            f"confirmed {t_held - t_follow:.1f} s")
    # The windows of docs/results.md, "How the windows are measured" (the same in
    # tests/tests/ardupilot_sitl.rs): A is the W s from the moment the hold is confirmed (the
    # end of its 10 s), B the W s from W + L after that moment.
    result["timeline"]["window_a_start_s"] = round(t_a, 1)
    t_b = t_a + args.window + args.late
    t_end = t_b + args.window
    last_print = 0.0
    while now() < t_end and time.monotonic() < deadline:
        rig.pump(0.2)
        if time.monotonic() - last_print > 15 and rig.samples:
            last_print = time.monotonic()
            s = rig.samples[-1]
            log("t+%.0f errors b2 %.2f b3 %.2f b4 %.2f copter h %.2f alt %+.2f; "
                "boat1 alt %.2f copter alt %.2f AMSL" % ((s[0] - t_a,) + s[1:6] + s[7:9]))
    if now() < t_end:
        rig.event("max runtime reached before the end of window B")
    result["window_a"] = window_stats(rig.samples, t_a, t_a + args.window)
    result["window_b"] = window_stats(rig.samples, t_b, t_end)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sitl-dir", default=os.environ.get("ARDUPILOT_SITL_DIR"),
                    help="the ArduPilot SITL directory (ardurover, arducopter, motorboat.parm, "
                         "copter.parm); default: ARDUPILOT_SITL_DIR")
    ap.add_argument("--window", type=float, default=120.0, help="window length, s")
    ap.add_argument("--late", type=float, default=180.0,
                    help="gap between the end of window A and the start of window B, s")
    ap.add_argument("--hold-timeout", type=float, default=150.0,
                    help="longest wait for the formation to be held after FOLLOW, s")
    ap.add_argument("--max-runtime", type=float, default=690.0, help="hard limit, s")
    ap.add_argument("--out", default="follow_baseline.json")
    ap.add_argument("--keep", action="store_true", help="keep the SITL working dirs")
    args = ap.parse_args()
    if not args.sitl_dir:
        ap.error("no ArduPilot SITL directory: set ARDUPILOT_SITL_DIR or pass --sitl-dir "
                 "(README, \"Real ArduPilot\": how to build the binaries)")
    args.sitl_dir = os.path.abspath(args.sitl_dir)
    missing = [f for f in ("ardurover", "arducopter", "motorboat.parm", "copter.parm")
               if not os.path.exists(os.path.join(args.sitl_dir, f))]
    if missing:
        ap.error(f"{args.sitl_dir} lacks {', '.join(missing)}")

    result = {"command": " ".join(sys.argv), "timeline": {}, "scenario": {
        "home": HOME, "boat_offsets_ne_m": BOAT_OFFSETS, "copter_offset_ned_m":
        [CENTROID_OFS[0], CENTROID_OFS[1], -COPTER_ALT],
        "circle": {"radius_m": RADIUS, "omega_rad_s": OMEGA, "speed_m_s": RADIUS * OMEGA,
                   "centre": "leader EKF origin", "sense": "clockwise",
                   "reference": "p(t) = R (cos wt, sin wt) north/east, t from drive start",
                   "command": "SET_POSITION_TARGET_LOCAL_NED type_mask 0x0DC7, 20 Hz, "
                              "v = v_ref + 0.5 (p_ref - p), |v| <= 1.5 m/s"}}}
    rig = Rig(args)

    def on_signal(signum, frame):
        raise KeyboardInterrupt()
    signal.signal(signal.SIGTERM, on_signal)
    rc = 0
    try:
        run(rig, args, result)
    except KeyboardInterrupt:
        rig.event("interrupted")
        rc = 130
    except Exception as e:  # report what was measured so far
        rig.event(f"failed: {type(e).__name__}: {e}")
        rc = 1
    finally:
        try:
            vs = rig.vehicles
            result["events"] = rig.events
            result["forwarded_messages"] = rig.forwarded
            result["leader_setpoints"] = rig.sp_count
            result["sample_gaps"] = rig.sample_gaps
            result["samples"] = len(rig.samples)
            result["gpi_counts"] = {v.name: v.gpi_count for v in vs.values()}
            result["final_modes"] = {v.name: {"mode": v.mode, "armed": v.armed}
                                     for v in vs.values()}
            result["leader_radius_error"] = stats(rig.leader_radius_err)
            result["runtime_s"] = round(now(), 1)
        finally:
            rig.stop()
    with open(args.out, "w") as f:
        json.dump(result, f, indent=2)
    log(f"wrote {args.out}")
    for k in ("window_a", "window_b"):
        w = result.get(k)
        if w:
            log(k + ": " + ", ".join(f"{n} rms {w[n]['rms']} max {w[n]['max']}"
                                     for n in ("boat2", "boat3", "boat4", "copter_horizontal",
                                               "copter_altitude") if w.get(n)))
    if rc == 0 and not (result.get("window_a") and result.get("window_b")):
        rc = 2
    return rc


if __name__ == "__main__":
    sys.exit(main())
