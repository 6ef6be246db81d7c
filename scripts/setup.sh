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
# pyproject.toml declares compatible ranges; requirements.lock the exact versions installed here
# and in CI (torch 2.13.0: this index's CPU build; an unconstrained `torch` pulls a multi-GB CUDA build)
python -m pip install -q -c requirements.lock -e ".${extras:+[$extras]}"
