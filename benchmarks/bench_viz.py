"""Render time of a filmstrip panel: meshes of 1k-40k faces, median of 3.

python benchmarks/bench_viz.py
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

import trimesh

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))
from h4d.viz.filmstrip import filmstrip  # noqa: E402


def main() -> None:
    print("| mesh | vertices | faces | 3-panel filmstrip (s) |")
    print("| --- | --- | --- | --- |")
    with tempfile.TemporaryDirectory() as tmp:
        for level in (3, 4, 5, 6):
            sphere = trimesh.creation.icosphere(subdivisions=level)
            times = []
            for _ in range(3):
                start = time.perf_counter()
                filmstrip([[("mesh", sphere.vertices, sphere.faces)] * 3], Path(tmp) / "s.png")
                times.append(time.perf_counter() - start)
            print(
                f"| icosphere {level} | {len(sphere.vertices)} | {len(sphere.faces)} | {statistics.median(times):.2f} |"
            )


if __name__ == "__main__":
    main()
