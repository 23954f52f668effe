"""Starts the ``sitl-plant`` binary (``SITL_PLANT_BIN``, default ``target/debug/sitl-plant``) with the given arguments,
waits until it listens on a TCP port, and stops it. Every wait is bounded."""

import contextlib
import os
import socket
import subprocess
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
PLANT_BIN = Path(os.environ.get("SITL_PLANT_BIN", REPO / "target" / "debug" / "sitl-plant"))


@contextlib.contextmanager
def running_plant(args, listen_port, timeout_s=20):
    """The plant run with ``args``, once ``listen_port`` accepts a connection; stopped on exit."""
    if not PLANT_BIN.exists():
        raise RuntimeError(f"{PLANT_BIN} not found: run `cargo build -p sitl-plant` first")
    proc = subprocess.Popen([str(PLANT_BIN), *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + timeout_s
        while True:
            if proc.poll() is not None:
                raise RuntimeError(f"plant exited: {proc.stderr.read()}")
            try:
                socket.create_connection(("127.0.0.1", listen_port), timeout=1).close()
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise RuntimeError("plant did not start listening")
                time.sleep(0.1)
        yield proc
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)
