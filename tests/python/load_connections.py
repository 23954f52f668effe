"""Memory and connections of the bridge under abuse (docs/reliability.md, "Memory and
connections"): a script, not a pytest module; it prints the figures.

    BRIDGE_BIN=target/release/bridge .venv/bin/python tests/python/load_connections.py

Starts the bridge (its embedded default, the built-in plant, on 127.0.0.1 port 0; see
``bridge_proc``) with RLIMIT_NOFILE raised to the hard limit for both processes, then:

1. ``--idle`` (default 20,000, capped by the descriptor limit) TCP connections opened to the
   API and left idle (no byte sent), held for ``--hold-s`` (default 15 s, beyond the API's
   10 s header timeout);
2. ``--ws`` (default 40) telemetry WebSockets at once, each sending one ``--ws-mib`` (64 MiB)
   message, streamed until the bridge closes the socket.

Throughout, ``GET /api/v1/status`` is polled every 0.2 s on a keep-alive connection opened
before the flood and on a fresh connection each time; the figures: the slowest answer of
each kind and how many fresh ones failed (closed at once: beyond ``max_connections``, or not
answered within 1 s), and the bridge's RSS (before, the peak, after). Exit status 1 when the
keep-alive poll ever took more than 1 s or the peak RSS reached 200 MB.
"""

import argparse
import asyncio
import base64
import os
import sys
import time

from bridge_proc import BRIDGE_BIN, Bridge, raise_nofile

CHUNK = 1 << 20


async def http_get(reader, writer, host):
    writer.write(f"GET /api/v1/status HTTP/1.1\r\nHost: {host}\r\n\r\n".encode())
    await writer.drain()
    head = await reader.readuntil(b"\r\n\r\n")
    length = 0
    for line in head.split(b"\r\n"):
        if line.lower().startswith(b"content-length:"):
            length = int(line.split(b":")[1])
    await reader.readexactly(length)
    return head.split(b" ")[1]


class Poll:
    """Polls /status on a keep-alive connection and on fresh ones until stopped."""

    def __init__(self, host, port):
        self.host, self.port = host, port
        self.kept_max = 0.0
        self.kept_failed = 0
        self.fresh_max = 0.0
        self.fresh_failed = 0
        self.fresh_ok = 0
        self.stop = asyncio.Event()

    async def run(self):
        hostport = f"{self.host}:{self.port}"
        kept = await asyncio.open_connection(self.host, self.port)
        while not self.stop.is_set():
            t0 = time.monotonic()
            try:
                await asyncio.wait_for(http_get(*kept, hostport), 1.0)
                self.kept_max = max(self.kept_max, time.monotonic() - t0)
            except (OSError, asyncio.TimeoutError, asyncio.IncompleteReadError):
                self.kept_failed += 1
                kept = await asyncio.open_connection(self.host, self.port)
            t0 = time.monotonic()
            try:
                r, w = await asyncio.wait_for(
                    asyncio.open_connection(self.host, self.port), 1.0)
                await asyncio.wait_for(http_get(r, w, hostport), 1.0)
                w.close()
                self.fresh_ok += 1
                self.fresh_max = max(self.fresh_max, time.monotonic() - t0)
            except (OSError, asyncio.TimeoutError, asyncio.IncompleteReadError):
                self.fresh_failed += 1
            await asyncio.sleep(0.2)


async def rss_watch(bridge, peak, stop):
    while not stop.is_set():
        peak[0] = max(peak[0], bridge.rss_mb())
        await asyncio.sleep(0.1)


async def idle_flood(host, port, n, hold_s):
    """Opens ``n`` connections, 200 at a time (each connect bounded by 2 s), holds them."""
    conns = []
    failed = 0

    async def one():
        return await asyncio.wait_for(asyncio.open_connection(host, port), 2.0)

    for start in range(0, n, 200):
        got = await asyncio.gather(*[one() for _ in range(min(200, n - start))],
                                   return_exceptions=True)
        for g in got:
            if isinstance(g, BaseException):
                failed += 1
            else:
                conns.append(g)
    await asyncio.sleep(hold_s)
    for _, w in conns:
        w.close()
    return len(conns), failed


async def ws_abuser(host, port, token, mib):
    """One WebSocket sending one huge binary message; (handshake status, MiB sent)."""
    try:
        r, w = await asyncio.open_connection(host, port)
    except OSError:
        return "connect failed", 0.0
    key = base64.b64encode(os.urandom(16)).decode()
    w.write((f"GET /api/v1/telemetry?token={token} HTTP/1.1\r\nHost: {host}:{port}\r\n"
             f"Upgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
             f"Sec-WebSocket-Version: 13\r\n\r\n").encode())
    await w.drain()
    head = await r.readuntil(b"\r\n\r\n")
    status = head.split(b" ")[1].decode()
    if status != "101":
        w.close()
        return status, 0.0
    size = mib * CHUNK
    # FIN + binary, masked, 64-bit length; the mask is zero so the payload is sent as is.
    w.write(bytes([0x82, 0x80 | 127]) + size.to_bytes(8, "big") + b"\0\0\0\0")
    sent = 0
    payload = b"x" * CHUNK
    try:
        while sent < size:
            w.write(payload)
            await asyncio.wait_for(w.drain(), 10.0)
            sent += CHUNK
    except (OSError, asyncio.TimeoutError):
        pass
    w.close()
    return status, sent / CHUNK


async def main(args):
    soft, hard = raise_nofile()
    bridge = Bridge(binary=args.bridge)
    try:
        host, port = bridge.base.removeprefix("http://").split(":")
        port = int(port)
        await asyncio.sleep(2.0)
        rss0 = bridge.rss_mb()
        print(f"RLIMIT_NOFILE: client {soft}/{hard}, bridge {bridge.nofile()}")
        print(f"bridge pid {bridge.pid}, RSS at start {rss0:.1f} MB")
        peak = [rss0]
        stop = asyncio.Event()
        watch = asyncio.create_task(rss_watch(bridge, peak, stop))
        n = min(args.idle, soft - 200)
        poll = Poll(host, port)
        poller = asyncio.create_task(poll.run())
        await asyncio.sleep(0.5)
        t0 = time.monotonic()
        held, refused = await idle_flood(host, port, n, args.hold_s)
        print(f"idle: {held} connections open ({refused} not opened, {n} asked), held "
              f"{args.hold_s:.0f} s, {time.monotonic() - t0:.1f} s in all; RSS peak "
              f"{peak[0]:.1f} MB, now {bridge.rss_mb():.1f} MB")
        t0 = time.monotonic()
        results = await asyncio.gather(*[
            ws_abuser(host, port, bridge.token, args.ws_mib) for _ in range(args.ws)])
        statuses = {}
        for s, _ in results:
            statuses[s] = statuses.get(s, 0) + 1
        most = max((m for _, m in results), default=0.0)
        print(f"websockets: {args.ws} x {args.ws_mib} MiB: handshakes {statuses}, at most "
              f"{most:.0f} MiB written before the bridge closed a socket, "
              f"{time.monotonic() - t0:.1f} s; RSS now {bridge.rss_mb():.1f} MB")
        poll.stop.set()
        await poller
        await asyncio.sleep(1.0)
        stop.set()
        await watch
        rss1 = bridge.rss_mb()
        print(f"status on a keep-alive connection: slowest {poll.kept_max * 1000:.0f} ms, "
              f"{poll.kept_failed} failed")
        print(f"status on fresh connections: {poll.fresh_ok} answered, slowest "
              f"{poll.fresh_max * 1000:.0f} ms, {poll.fresh_failed} failed or > 1 s")
        print(f"RSS: start {rss0:.1f} MB, peak {peak[0]:.1f} MB, end {rss1:.1f} MB")
        ok = poll.kept_failed == 0 and poll.kept_max < 1.0 and peak[0] < 200.0
        return 0 if ok else 1
    finally:
        bridge.stop()


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--bridge", default=str(BRIDGE_BIN))
    p.add_argument("--idle", type=int, default=20_000)
    p.add_argument("--hold-s", type=float, default=15.0)
    p.add_argument("--ws", type=int, default=40)
    p.add_argument("--ws-mib", type=int, default=64)
    sys.exit(asyncio.run(main(p.parse_args())))
