#!/usr/bin/env bash
# Refreshes the dashboard's screenshots in docs/screenshots/ (the README shows them): runs the
# browser test (tests/tests/browser.rs) with SCREENSHOTS_DIR set there. The ordinary test runs
# write their screenshots under the target directory instead, so they leave the tree clean.
# Needs Debian's chromium and chromium-driver (scripts/setup.sh installs them). Review the
# new pictures with `git diff --stat docs/screenshots` and commit them.
set -euo pipefail
cd "$(dirname "$0")/.."

SCREENSHOTS_DIR="$PWD/docs/screenshots" \
  cargo test -p tests --test browser --locked -- --nocapture
rm -f docs/screenshots/failure.png
git status --short docs/screenshots
