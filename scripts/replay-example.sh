#!/usr/bin/env bash
# Records a 35-s mission of the paper's formation against the built-in plant
# (config/paper.toml: force + attitude profiles at 100 Hz, improved law), stops it, then
# replays the recording with the recorded law and with the paper's law:
#   out/replay/same/replay.json    commands identical to the recording (all of them)
#   out/replay/paper/replay.json   what the paper's law would have commanded instead
#   out/replay/paper/commands.svg  docs/figures/replay-paper-commands.svg
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -p bridge --locked
bin="${CARGO_TARGET_DIR:-target}/release/bridge"   # where cargo put it
out=out/replay
rm -rf "$out" && mkdir -p "$out"
"$bin" serve --config config/paper.toml --bind 127.0.0.1:0 >"$out/serve.txt" 2>"$out/serve.log" &
pid=$!
trap 'kill "$pid" 2>/dev/null || true' EXIT
for _ in $(seq 50); do grep -q '^ready' "$out/serve.txt" && break; sleep 0.2; done
token=$(grep -o 'token=[0-9a-f]*' "$out/serve.txt" | cut -d= -f2)
api=$(grep -o 'http://127.0.0.1:[0-9]*' "$out/serve.txt" | head -1)
sleep 3
curl -sf -X POST -H "Authorization: Bearer $token" "$api/api/v1/mission/start" >/dev/null
sleep 35
kill -INT "$pid"
wait "$pid" || true
trap - EXIT
tlog=$(grep -o 'logs/bridge-[0-9]*\.tlog' "$out/serve.txt" | head -1)
"$bin" replay "$tlog" --out "$out/same"
"$bin" replay "$tlog" --profile paper --out "$out/paper"
