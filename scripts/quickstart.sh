#!/usr/bin/env bash
# Install h4d and run the main job (`h4d run`) on ../shared/data, or the embedded default.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
. .venv/bin/activate
h4d run "$@"
