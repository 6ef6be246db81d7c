"""Regenerate the embedded default motion, src/h4d/data/assets/embedded_motion.npz.

    python scripts/make_embedded_motion.py [--data ../shared/data]

Five short CMU clips (a walk and a salsa for training, a hop for the test split, a
run-and-leap and a lambada for the novel split, so every evaluation set of the embedded
dataset exists), retargeted by h4d.motion.load_clip onto open-smpl (mean shape) at 30 fps.
Poses are stored as float16 (0.002 rad steps at pi), root translation as float32.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "src"))

from h4d.errors import InputError  # noqa: E402
from h4d.io import save_npz_atomic  # noqa: E402

OUT = REPO / "src" / "h4d" / "data" / "assets" / "embedded_motion.npz"
FPS = 30.0
BODY = "open-smpl"
# (trial, split, first second, seconds): splits follow data/cmu/SPLIT.tsv
CLIPS = (
    ("131_01", "train", 0.0, 8.0),  # start, walk, stop
    ("60_10", "train", 0.0, 8.0),  # salsa dance
    ("131_03", "test", 0.0, 8.0),  # start, hop, stop
    ("49_04", "novel", 0.0, 10.0),  # run, leap: all of it (2.1 s at its decided 120 fps)
    ("55_02", "novel", 2.0, 8.0),  # lambada dance (novel subject and action)
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="../shared/data", help="the shared data folder with cmu/")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()

    from h4d.body.model import BodyModel
    from h4d.motion import cmu_trials, load_clip

    body = BodyModel.load(BODY)
    rest = body.rest_joints().detach().numpy()[0].astype(np.float64)
    splits = {t.trial: t.split for t in cmu_trials(args.data)}
    names, subjects, split_names, poses, trans = [], [], [], [], []
    for trial, split, first_s, seconds in CLIPS:
        if splits.get(trial) != split:
            raise InputError(f"trial {trial} is '{splits.get(trial)}' in SPLIT.tsv, expected '{split}'", args.data)
        clip = load_clip(trial, args.data, fps=FPS, rest_joints=rest)
        a, b = int(round(first_s * FPS)), int(round((first_s + seconds) * FPS))
        if clip.num_frames < b:
            b = clip.num_frames
        names.append(trial), subjects.append(clip.subject or trial.split("_")[0]), split_names.append(split)
        poses.append(clip.poses[a:b]), trans.append(clip.trans[a:b])
        print(f"{trial} {split:5s} frames {a}-{b} of {clip.num_frames} ({(b - a) / FPS:.1f} s)")
    lengths = [len(p) for p in poses]
    save_npz_atomic(
        args.out,
        names=np.array(names),
        subjects=np.array(subjects),
        splits=np.array(split_names),
        frame_offsets=np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64),
        poses=np.concatenate(poses).astype(np.float16),
        trans=np.concatenate(trans).astype(np.float32),
        fps=np.float64(FPS),
        body=np.array(BODY),
        body_fingerprint=np.array(body.fingerprint),
    )
    print(f"wrote {args.out} ({args.out.stat().st_size / 1024:.0f} KB, {sum(lengths)} frames)")


if __name__ == "__main__":
    main()
