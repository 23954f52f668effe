#!/usr/bin/env bash
# Installs everything a fresh machine needs for the tests (idempotent):
#   * Debian's chromium and chromium-driver (the dashboard's browser test),
#   * a Python venv at .venv with pymavlink, pytest, eclipse-zenoh and prometheus_client
#     (tests/python/requirements.txt) and
#     numpy for the Python reference of scripts/speed-vs-python.sh
#     (scripts/reference/requirements.txt),
#   * cargo-nextest, which runs the Rust suites (cargo install, only where it is missing),
#   * the Rust crates (cargo fetch).
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v chromium >/dev/null || ! command -v chromedriver >/dev/null; then
  if [ "$(id -u)" -eq 0 ]; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver >/dev/null
  else
    sudo apt-get update -qq
    sudo DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver >/dev/null
  fi
fi

if [ ! -x .venv/bin/python ] || ! .venv/bin/python -c "import pymavlink, pytest, schemathesis, numpy, zenoh, prometheus_client" 2>/dev/null; then
  python3 -m venv .venv
  .venv/bin/pip install -q -r tests/python/requirements.txt -r scripts/reference/requirements.txt
fi

if ! cargo nextest --version >/dev/null 2>&1; then
  cargo install --locked cargo-nextest
fi

cargo fetch --locked -q
