#!/usr/bin/env bash
# Installs coher-kit and its test dependencies into ./.venv (idempotent).
# torch 2.13.0 comes from PyTorch's CPU wheel index when it answers within a few seconds (the CPU
# build, about 200 MB); TORCH_INDEX_URL names another index, and TORCH_INDEX_URL= (empty) skips it.
# Otherwise it is the plain pin from pip's default index, which on Linux is the multi-GB CUDA build.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
TORCH_PIN="torch==2.13.0"
TORCH_INDEX_URL=${TORCH_INDEX_URL-https://download.pytorch.org/whl/cpu}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
reachable() {  # whether the index answers within 5 s
  .venv/bin/python -c 'import sys, urllib.request; urllib.request.urlopen(sys.argv[1], timeout=5)' \
    "${1%/}/torch/" >/dev/null 2>&1
}
if [ -n "$TORCH_INDEX_URL" ] && reachable "$TORCH_INDEX_URL" \
    && .venv/bin/python -m pip install -q --index-url "$TORCH_INDEX_URL" "$TORCH_PIN"; then
  echo "setup: $TORCH_PIN from $TORCH_INDEX_URL"
else
  [ -z "$TORCH_INDEX_URL" ] || echo "setup: $TORCH_INDEX_URL not reachable; $TORCH_PIN from pip's default index" >&2
  .venv/bin/python -m pip install -q "$TORCH_PIN"
fi
.venv/bin/python -m pip install -q -e ".[test]"
# Browser tests use Debian's chromium (never `playwright install`); CI (CI=true) fails without it.
if ! command -v chromium >/dev/null 2>&1 && command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null) \
    || echo "setup: could not install chromium; browser tests will be skipped (and fail with CI=true)" >&2
fi
echo "setup: done; activate with: . .venv/bin/activate"
