"""Starts the bridge binary (``BRIDGE_BIN``, default ``target/debug/bridge``) with its
embedded default (the built-in plant) on 127.0.0.1 port 0 (or with other arguments), in a temporary directory (its
recording goes there), and reads the API's address from its output. Every wait is bounded.
"""

import os
import re
import resource
import secrets
import subprocess
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
BRIDGE_BIN = Path(os.environ.get("BRIDGE_BIN", REPO / "target" / "debug" / "bridge"))


def raise_nofile():
    """Raises this process's RLIMIT_NOFILE soft limit to the hard limit; (soft, hard) now."""
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if soft < hard:
        resource.setrlimit(resource.RLIMIT_NOFILE, (hard, hard))
    return resource.getrlimit(resource.RLIMIT_NOFILE)


class Bridge:
    """A running bridge: ``base`` (http://127.0.0.1:PORT), ``token``, ``pid``."""

    def __init__(self, binary=BRIDGE_BIN, timeout_s=60.0, env=None, args=None):
        """`args`: the command line after the binary (default the embedded default on
        127.0.0.1 port 0)."""
        self.dir = tempfile.TemporaryDirectory(prefix="bridge-")
        self.token = secrets.token_hex(16)
        child_env = dict(os.environ, BRIDGE_API_TOKEN=self.token, **(env or {}))
        # The child inherits the raised descriptor limit.
        raise_nofile()
        self.proc = subprocess.Popen(
            [str(binary), *(args or ["--bind", "127.0.0.1:0"])], cwd=self.dir.name, env=child_env,
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.pid = self.proc.pid
        self.base = None
        found = threading.Event()

        def read():
            for line in self.proc.stdout:
                m = re.search(r"API on (http://[0-9.:]+)/api/v1", line)
                if m and not found.is_set():
                    self.base = m.group(1)
                    found.set()

        threading.Thread(target=read, daemon=True).start()
        if not found.wait(timeout_s):
            self.stop()
            raise RuntimeError(f"the bridge did not print its API address in {timeout_s} s")

    def rss_mb(self):
        """The bridge's resident set (MB, from /proc)."""
        for line in Path(f"/proc/{self.pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
        return float("nan")

    def nofile(self):
        """The bridge's RLIMIT_NOFILE (soft, hard)."""
        for line in Path(f"/proc/{self.pid}/limits").read_text().splitlines():
            if line.startswith("Max open files"):
                f = line.split()
                return int(f[3]), int(f[4])
        return None

    def stop(self, timeout_s=30.0):
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout_s)
        self.dir.cleanup()


def wait_http(url, timeout_s=30.0):
    """Waits until ``url`` answers (any status)."""
    import urllib.error
    import urllib.request
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            urllib.request.urlopen(url, timeout=2).close()
            return
        except urllib.error.HTTPError:
            return
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)
