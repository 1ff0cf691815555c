#!/usr/bin/env bash
# Sets up a virtual environment with everything the tests need, lints, and runs the suite.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -e '.[test]'
# The browser tests drive Debian's Chromium (never Playwright's own browser download,
# which cannot work on a closed network); install it where it is missing and we can.
chromium="${GCS_PLANNER_CHROMIUM:-/usr/bin/chromium}"
if [ ! -x "$chromium" ] && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo "installing chromium for the browser tests"
    apt-get update -qq || true
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null \
        || echo "chromium could not be installed: the browser tests will skip" >&2
fi
.venv/bin/ruff check .
.venv/bin/python -m pytest -q "$@"
