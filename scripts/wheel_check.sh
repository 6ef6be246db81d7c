#!/usr/bin/env bash
# h4d as a user meets it: build the wheel, install it into a clean virtualenv (the lock's
# versions), and from an empty folder run `h4d run --embedded` and the examples against the
# installed package (the suite's own tests of them, with their assertions) - a file missing
# from the package data fails here. Used by scripts/test.sh; `--list` prints those tests.
set -euo pipefail
cd "$(dirname "$0")/.."
# the tests that run on the wheel (scripts/test.sh leaves them out of the checkout's run)
USER_TESTS=(tests/test_examples.py tests/test_cli_pipeline.py::test_run_main_job_on_the_embedded_default)
if [ "${1:-}" = "--list" ]; then printf '%s\n' "${USER_TESTS[@]}"; exit 0; fi
repo="$PWD"
work="$(mktemp -d /tmp/h4d-wheel.XXXXXX)"
trap 'rm -rf "$work"' EXIT
.venv/bin/python -m pip wheel -q --no-deps --no-build-isolation -w "$work/dist" .  # setuptools from .venv
wheel="$(ls "$work"/dist/h4d-*.whl)"
echo "scripts/wheel_check.sh: built $(basename "$wheel") ($(du -h "$wheel" | cut -f1))"
python3 -m venv "$work/venv"
"$work/venv/bin/python" -m pip install -q -c requirements.lock "$wheel"
mkdir "$work/empty" && cd "$work/empty"
export PATH="$work/venv/bin:$PATH"
python -c "import h4d, sys; assert 'site-packages' in h4d.__file__, h4d.__file__; print('h4d', h4d.__version__, 'from', h4d.__file__)"
h4d --version
# the suite's tests that run h4d as a user does, on this installation (H4D_WHEEL_BIN): the
# pytest process is the checkout's, every h4d it starts is the wheel's
H4D_WHEEL_BIN="$work/venv/bin" OMP_NUM_THREADS=1 "$repo/.venv/bin/python" -m pytest -q -p no:cacheprovider \
  --rootdir "$repo" $(printf "$repo/%s " "${USER_TESTS[@]}")
echo "scripts/wheel_check.sh: the installed wheel runs h4d run --embedded and the examples"
