"""The mean posture of CMU's training motions, the prior of the no-T-pose rest alignment:
per SMPL joint, the chordal mean of its local rotation over every frame of the train-split
trials that import on a T-pose (h4d.motion.rest_alignment.MEAN_POSTURE_JOINTS says which
joints use it). Those imports align on the T-pose, so they do not depend on the prior.

    python scripts/fit_mean_posture.py --data ../shared/data -o src/h4d/motion/assets/mean_posture.npz
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from tqdm import tqdm

from h4d.body.joints import SMPL_JOINT_NAMES
from h4d.body.rotations import rotation_angle
from h4d.io import save_npz_atomic
from h4d.motion.clips import cmu_trials, default_rest_joints, import_motion
from h4d.motion.rest_alignment import mean_rotation
from h4d.paths import packaged


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, default=None, help="the folder holding cmu/ (default: ../shared/data)")
    parser.add_argument("-o", "--out", type=Path, default=packaged("motion", "assets", "mean_posture.npz"))
    parser.add_argument("--every", type=int, default=2, help="use every n-th frame (they are 60-120 fps)")
    args = parser.parse_args()
    shipped = packaged("motion", "assets", "mean_posture.npz")
    if not shipped.exists():  # the importer reads it; T-pose imports do not depend on its values
        save_npz_atomic(shipped, rotations=np.tile(np.eye(3), (len(SMPL_JOINT_NAMES), 1, 1)))
    rest = default_rest_joints()
    rotations, used = [], []
    for entry in tqdm([e for e in cmu_trials(args.data) if e.split == "train"], desc="train trials", unit="trial"):
        _, result, _, _ = import_motion(entry.trial, args.data, rest, reference="auto")
        if result.reference != "pose":  # no T-pose: its alignment is what the prior is for
            continue
        rotations.append(result.rotations[:: args.every])
        used.append(entry.trial)
    frames = np.concatenate(rotations)  # (F, 24, 3, 3)
    mean = np.stack([mean_rotation(frames[:, j]) for j in range(len(SMPL_JOINT_NAMES))])
    save_npz_atomic(args.out, rotations=mean, trials=np.array(used), frames=np.int64(len(frames)))
    for name, angle in zip(SMPL_JOINT_NAMES, rotation_angle(mean)):
        print(f"{name:15s} {angle:6.1f} deg from the rest pose")
    print(f"{args.out}: {len(used)} trials, {len(frames)} frames")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
