#!/usr/bin/env bash
# Create .venv with the pinned dependencies and shimmy_ros installed (reinstalled on every run, so it matches the source).
# Safe to run again: an existing .venv is reused and only what is missing is installed.
# Then compile the model ahead into the installed package (numba's cache, for every user), so a first start is warm.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PYTHON" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r requirements.txt
.venv/bin/python -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation --force-reinstall .
# -P: import the installed copy (not ./shimmy_ros): numba caches per source file
.venv/bin/python -P -m shimmy_ros.core.precompile --ship
# tf2_msgs/msg/TFMessage has no wheel: build its type support (a few seconds) so /tf is published
.venv/bin/python scripts/build_tf2_msgs.py || echo 'setup: no tf2_msgs type support: /tf is recorded only'
# Foxglove's TypeScript MCAP readers for test/test_ts_mcap.py (pinned by test/ts_mcap/package-lock.json; about 4 s)
! command -v npm >/dev/null || npm ci --prefix test/ts_mcap --no-audit --no-fund --loglevel=error || echo 'setup: npm ci failed: test/test_ts_mcap.py will retry it'
