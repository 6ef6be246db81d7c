"""How much two builds of the dataset differ where the metrics look: the ground-truth body.

    python scripts/compare_builds.py OLD_BUILD NEW_BUILD [--splits test test_id novel val]

For every evaluation window of each split (the same windows in both builds, or an error), the
mean distance (mm) between the two builds' naked ground-truth vertices (the window's identity
shape, its poses and translation, a whole window) — the most any PVE against that ground truth can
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

from h4d.body.model import BodyModel
from h4d.data.store import load_clips, load_identities, load_windows
from h4d.data.windows import WINDOW


class Build:
    """A built dataset folder's clips, windows and identity shapes, read once."""

    def __init__(self, root: Path):
        self.clips, self.windows = load_clips(root), load_windows(root)
        self.betas = torch.from_numpy(load_identities(root).betas.astype(np.float32))


def window_displacements(old: Build, new: Build, split: str, body: BodyModel) -> tuple[np.ndarray, list[str]]:
    """(W,) mean ground-truth vertex distance in mm per window of `split`, and each window's source."""
    if (
        split not in old.windows
        or split not in new.windows
        or not np.array_equal(old.windows[split], new.windows[split])
    ):
        raise SystemExit(f"split {split!r}: the two builds do not have the same windows")
    out, sources = [], []
    for clip, start, identity in old.windows[split][:, :3]:
        first = old.clips.frame_offsets[clip] + start
        frames = slice(first, first + WINDOW)
        shape = old.betas[identity][None].expand(WINDOW, -1)
        a, b = (
            body(shape, torch.from_numpy(c.poses[frames]), torch.from_numpy(c.trans[frames])).vertices
            for c in (old.clips, new.clips)
        )
        out.append(float((a - b).norm(dim=-1).mean()) * 1000.0)
        sources.append(str(old.clips.sources[clip]))
    return np.array(out), sources


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("old", type=Path)
    parser.add_argument("new", type=Path)
    parser.add_argument("--splits", nargs="+", default=["test", "test_id", "novel", "val"])
    args = parser.parse_args(argv)
    old, new = Build(args.old), Build(args.new)
    if not np.array_equal(old.clips.frame_offsets, new.clips.frame_offsets) or not torch.equal(old.betas, new.betas):
        raise SystemExit("the two builds do not have the same clips and identities")
    body = BodyModel.load("open-smpl")
    print("| split | windows | mean (mm) | worst window (mm) | clips that moved most (mm) |\n|---|---|---|---|---|")
    with torch.no_grad():
        for split in args.splits:
            moved, sources = window_displacements(old, new, split, body)
            per_clip = defaultdict(list)
            for value, source in zip(moved, sources):
                per_clip[source].append(value)
            top = sorted(((np.mean(v), Path(k).stem) for k, v in per_clip.items()), reverse=True)[:3]
            print(
                f"| {split} | {len(moved)} | {moved.mean():.2f} | {moved.max():.2f} | "
                + ", ".join(f"{n} {v:.1f}" for v, n in top)
                + " |"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
