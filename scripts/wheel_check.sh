#!/usr/bin/env bash
# h4d as a user meets it: build the wheel, install it into a clean virtualenv (the lock's
# versions), and from an empty folder run `h4d run --embedded` and the examples against the
# installed package - a file missing from the package data fails here. Used by .ci/run.
set -euo pipefail
cd "$(dirname "$0")/.."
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
OMP_NUM_THREADS=1 h4d run --embedded --out out
test -s out/report/index.html && test -s out/preview.png
OMP_NUM_THREADS=1 python "$repo/examples/reconstruct_folder.py" --demo -o rec
test -s rec/clothed.glb
OMP_NUM_THREADS=1 python "$repo/examples/retarget_person.py" --demo -o rt
test -s rt/retargeted.glb
bvh="$(find "${H4D_SHARED_DATA:-$repo/../shared/data}/cmu/bvh" -name '*.bvh' 2>/dev/null | sort | head -1)"
if [ -n "$bvh" ]; then
  python "$repo/examples/bvh_to_glb.py" "$bvh" -o motion.glb --seconds 2 && test -s motion.glb
fi
echo "scripts/wheel_check.sh: the installed wheel runs h4d run --embedded and the examples"
