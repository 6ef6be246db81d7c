#!/usr/bin/env bash
# Create .venv (if needed) and install h4d with the extras named in $1 (e.g. "build,test").
set -euo pipefail
cd "$(dirname "$0")/.."
extras="${1:-}"
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
. .venv/bin/activate
python -m pip install -q --upgrade pip >/dev/null 2>&1 || true
# torch is pinned to the CPU build in pyproject.toml (a plain `torch` pulls a multi-GB CUDA build)
python -m pip install -q -e ".${extras:+[$extras]}"
