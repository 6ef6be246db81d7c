#!/usr/bin/env bash
# Install h4d with its build and test extras and run the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh build,test
bash scripts/browser.sh
# the Khronos glTF validator for the export tests (pinned in tools/gltf-validator/package-lock.json)
if command -v npm >/dev/null 2>&1; then
  (cd tools/gltf-validator && npm ci --no-audit --no-fund --loglevel=error) || echo "scripts/test.sh: npm ci failed; the glTF validator test will fail under CI"
fi
. .venv/bin/activate
ruff check src tests scripts benchmarks examples
ruff format --check src tests scripts benchmarks examples
mypy  # the public API ([tool.mypy] in pyproject.toml)
if [ $# -eq 0 ]; then
  # the whole suite; the tests that run h4d as a user does (`h4d run`, the examples) run once,
  # on the built wheel in a clean virtualenv from an empty folder (scripts/wheel_check.sh)
  # two workers (pytest-xdist), each test module on one of them (its fixtures built once)
  python -m pytest -q -ra --durations=30 -n 2 --dist loadscope $(bash scripts/wheel_check.sh --list | sed 's/^/--deselect /')
  bash scripts/wheel_check.sh
else
  python -m pytest -q -ra --durations=30 "$@"
fi
