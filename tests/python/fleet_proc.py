"""Processes of the fleet tests: a Zenoh router (``bridge router``), bridges with their own
built-in plant on a router (``bridge serve --broker ... --formation NAME``) and the fleet
server (``bridge fleet``), each on free ports of 127.0.0.1, from ``BRIDGE_BIN`` (default
``target/debug/bridge``). Every wait is bounded; each process's output is kept for the
failure report.
"""

import json
import os
import re
import secrets
import signal
import socket
import subprocess
import tempfile
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

from bridge_proc import BRIDGE_BIN, raise_nofile

# Two boats and the copter at 50 Hz with the stock GUIDED profiles: three of them fit on a
# loaded 2-core machine beside the router and the fleet server.
BRIDGE_TOML = """
[origin]
lat_deg = -35.363261
lon_deg = 149.16523
alt_m = 584.0

[mission]
reference = { kind = "circle", centre = [0.0, 0.0], radius = 5.0, omega = 0.1, phase = 0.0 }
profile = "improved"
usv_actuation = "velocity"
uav_actuation = "velocity"
control_rate_hz = 50.0
telemetry_rate_hz = 10.0
saturation = true

[formation]
usv_offsets = [[0.0, 0.0], [3.0, 0.0]]
uav_offset = [0.0, 0.0]
altitude = 3.0

[streams]
position_hz = 50.0

[failsafe]
stale_s = 3.0

[plant]
base_port = 0
ready_after_s = 0.5
usvs = 2
uav = true
"""


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Proc:
    """A child process whose output lines are kept; ``wait_for(regex)`` returns the match."""

    def __init__(self, args, env=None, cwd=None, name="process"):
        raise_nofile()
        self.name = name
        self.lines = []
        self.cond = threading.Condition()
        self.proc = subprocess.Popen([str(a) for a in args], cwd=cwd,
                                     env=dict(os.environ, **(env or {})),
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     text=True)
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.proc.stdout:
            with self.cond:
                self.lines.append(line.rstrip("\n"))
                self.cond.notify_all()

    def wait_for(self, pattern, timeout_s=60.0):
        rx = re.compile(pattern)
        deadline = time.monotonic() + timeout_s
        with self.cond:
            seen = 0
            while True:
                for line in self.lines[seen:]:
                    m = rx.search(line)
                    if m:
                        return m
                seen = len(self.lines)
                left = deadline - time.monotonic()
                if left <= 0 or self.proc.poll() is not None:
                    raise RuntimeError(f"{self.name}: no {pattern!r} within {timeout_s} s:\n"
                                       + "\n".join(self.lines[-40:]))
                self.cond.wait(min(left, 0.2))

    def output(self, last=60):
        with self.cond:
            return f"--- {self.name} ---\n" + "\n".join(self.lines[-last:])

    def kill(self):
        """SIGKILL: nothing is said to the router, the socket just closes."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
            self.proc.wait(10)

    def terminate(self):
        """SIGTERM without waiting: the process stops as it does on a user's signal."""
        if self.proc.poll() is None:
            self.proc.terminate()

    def stop(self, timeout_s=30.0):
        if self.proc.poll() is None:
            self.terminate()
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.kill()


def router(port):
    p = Proc([BRIDGE_BIN, "router", "--listen", f"tcp/127.0.0.1:{port}"], name="router")
    p.wait_for(r"^ready", 30)
    return p


class FleetBridge:
    """A bridge of formation ``name`` on the router at ``port``: ``base``, ``token``."""

    def __init__(self, name, port, extra_toml=""):
        self.name = name
        self.dir = tempfile.TemporaryDirectory(prefix=f"bridge-{name}-")
        cfg = Path(self.dir.name) / "bridge.toml"
        cfg.write_text(BRIDGE_TOML + extra_toml)
        self.token = secrets.token_hex(16)
        self.p = Proc([BRIDGE_BIN, "serve", "--config", cfg, "--bind", "127.0.0.1:0",
                       "--broker", f"tcp/127.0.0.1:{port}", "--formation", name],
                      env={"BRIDGE_API_TOKEN": self.token}, cwd=self.dir.name,
                      name=f"bridge {name}")
        self.base = self.p.wait_for(r"API on (http://[0-9.:]+)/api/v1").group(1)

    def get(self, path):
        with urllib.request.urlopen(self.base + path, timeout=5) as r:
            return r.read()

    def status(self):
        return json.loads(self.get("/api/v1/status"))

    def stop(self):
        self.p.stop()
        self.dir.cleanup()


class FleetServer:
    """``bridge fleet`` on the router at ``port`` with ``keys`` (name -> key): ``base``,
    ``token``."""

    def __init__(self, port, keys):
        self.token = secrets.token_hex(16)
        args = [BRIDGE_BIN, "fleet", "--broker", f"tcp/127.0.0.1:{port}", "--bind",
                "127.0.0.1:0", "--token", self.token]
        for name, key in keys.items():
            args += ["--key", f"{name}={key}"]
        self.p = Proc(args, name="fleet")
        self.base = self.p.wait_for(r"API on (http://[0-9.:]+)/api/v1").group(1)

    def call(self, method, path, body=None, token=True):
        """(status, JSON) of ``method path`` on the fleet server's API."""
        data = None if body is None else json.dumps(body).encode()
        req = urllib.request.Request(self.base + "/api/v1" + path, data=data, method=method)
        if token:
            req.add_header("Authorization", f"Bearer {self.token}")
        if data is not None:
            req.add_header("Content-Type", "application/json")
        try:
            with urllib.request.urlopen(req, timeout=10) as r:
                return r.status, json.loads(r.read())
        except urllib.error.HTTPError as e:
            return e.code, json.loads(e.read() or b"null")

    def formations(self):
        st, body = self.call("GET", "/formations")
        assert st == 200, body
        return {f["name"]: f for f in body["formations"]}, body

    def stop(self):
        self.p.stop()


def wait(what, pred, timeout_s, step_s=0.1):
    """Polls ``pred`` until it returns something truthy; that value, or AssertionError."""
    deadline = time.monotonic() + timeout_s
    last = None
    while time.monotonic() < deadline:
        last = pred()
        if last:
            return last
        time.sleep(step_s)
    raise AssertionError(f"{what}: not within {timeout_s} s (last {last!r})")
