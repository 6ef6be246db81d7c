"""Timings of the clothing pipeline: one identity (MakeHuman assets and procedural), the
pose term for a 30-frame window, and reloading identities.

    python benchmarks/bench_clothing.py [--data-root ../shared/data] [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import torch


def timed(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def main() -> None:
    from h4d.body.makehuman import MakehumanBody
    from h4d.body.model import BodyModel
    from h4d.clothing.assets import resolve_data_root
    from h4d.clothing.identities import load_identities, make_identities, save_identities

    ap = argparse.ArgumentParser()
    ap.add_argument("--data-root", default="../shared/data")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    body = BodyModel.load("open-smpl")
    mh = MakehumanBody.load("open-smpl")
    print(f"torch threads {torch.get_num_threads()}, body {body.name} ({body.num_vertices} vertices)")
    root = resolve_data_root(args.data_root)
    if root is not None:
        make_identities(0, 1, 1, root, body, mh, progress=False)  # warm caches
        t = timed(lambda: make_identities(0, 1, 1, root, body, mh, progress=False), args.repeats)
        print(f"one identity, MakeHuman assets (fit + offsets + pose basis): {t:.2f} s")
    t = timed(lambda: make_identities(0, 1, 1, None, body, mh, progress=False), args.repeats)
    print(f"one identity, procedural garments: {t:.3f} s")
    ids = make_identities(0, 4, 2, root, body, mh, progress=False)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "identities.npz"
        save_identities(path, ids, body)
        t = timed(lambda: load_identities(path, body), args.repeats)
        print(f"load {len(ids)} identities: {t * 1e3:.0f} ms ({path.stat().st_size / 1e6:.2f} MB)")
    pose = torch.randn(30, 72, generator=torch.Generator().manual_seed(0)) * 0.3
    for threads in (1, torch.get_num_threads()):
        torch.set_num_threads(threads)
        for x in ids[:2]:
            x.offsets_for(pose)
            t = timed(lambda: x.offsets_for(pose), 50)
            print(f"pose term, 30 frames x {body.num_vertices} vertices, {threads} thread(s), {x.id}: {t * 1e3:.2f} ms")


if __name__ == "__main__":
    main()
