#!/usr/bin/env bash
# Install h4d with its build and test extras and run the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh build,test
bash scripts/browser.sh
. .venv/bin/activate
python -m pytest -q -ra --durations=30 "$@"
