"""How much two builds of the dataset differ where the metrics look: the ground-truth body.

    python scripts/compare_builds.py OLD_BUILD NEW_BUILD [--splits test test_id novel val]

For every evaluation window of each split (the same windows in both builds, or an error), the
mean distance (mm) between the two builds' naked ground-truth vertices (the window's identity
shape, its poses and translation, 30 frames) — the most any PVE against that ground truth can
move for a fixed prediction — averaged over the windows, with the worst window and the mean
per source clip. A changed importer changes the builds; this says by how much.
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import torch

from h4d.body.files import load_body_arrays
from h4d.body.model import BodyModel
from h4d.data.store import load_clips, load_identities, load_windows


def window_displacements(old: Path, new: Path, split: str, body: BodyModel) -> tuple[np.ndarray, list[str]]:
    """(W,) mean ground-truth vertex distance in mm per window of `split`, and each window's source."""
    clips_a, clips_b = load_clips(old), load_clips(new)
    windows_a, windows_b = load_windows(old), load_windows(new)
    if split not in windows_a or not np.array_equal(windows_a[split], windows_b[split]):
        raise SystemExit(f"split {split!r}: the two builds do not have the same windows")
    if not np.array_equal(clips_a.frame_offsets, clips_b.frame_offsets):
        raise SystemExit("the two builds do not have the same clips")
    betas = torch.from_numpy(load_identities(old).betas.astype(np.float32))
    out, sources = [], []
    for clip, start, identity in windows_a[split][:, :3]:
        frames = slice(clips_a.frame_offsets[clip] + start, clips_a.frame_offsets[clip] + start + 30)
        shape = betas[identity][None].expand(30, -1)
        a, b = (body(shape, torch.from_numpy(c.poses[frames]), torch.from_numpy(c.trans[frames])).vertices
                for c in (clips_a, clips_b))
        out.append(float((a - b).norm(dim=-1).mean()) * 1000.0)
        sources.append(str(clips_a.sources[clip]))
    return np.array(out), sources


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("old", type=Path)
    parser.add_argument("new", type=Path)
    parser.add_argument("--splits", nargs="+", default=["test", "test_id", "novel", "val"])
    args = parser.parse_args(argv)
    arrays, name = load_body_arrays("open-smpl")
    body = BodyModel(arrays, name)
    print("| split | windows | mean (mm) | worst window (mm) | clips that moved most (mm) |\n|---|---|---|---|---|")
    with torch.no_grad():
        for split in args.splits:
            moved, sources = window_displacements(args.old, args.new, split, body)
            per_clip = defaultdict(list)
            for value, source in zip(moved, sources):
                per_clip[source].append(value)
            top = sorted(((np.mean(v), Path(k).stem) for k, v in per_clip.items()), reverse=True)[:3]
            print(f"| {split} | {len(moved)} | {moved.mean():.2f} | {moved.max():.2f} | "
                  + ", ".join(f"{n} {v:.1f}" for v, n in top) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
