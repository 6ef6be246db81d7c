"""h4d.data.recombine: limbs move as whole chains, from real training frames, and the bodies
the dataset poses are the recombined poses' bodies."""

import numpy as np
import pytest
import torch

from h4d.body.joints import SMPL_PARENTS
from h4d.data.dataset import Open4DDataset
from h4d.data.frame_cache import FrameCache, build_frame_cache
from h4d.data.recombine import limb_chains, recombine_limbs
from h4d.errors import InputError
from conftest import toy_pose_offsets

# SMPL's kinematic tree, written out: the joints below each hip, collar and the neck
SMPL_LIMBS = [[1, 4, 7, 10], [2, 5, 8, 11], [13, 16, 18, 20, 22], [14, 17, 19, 21, 23], [12, 15]]


def test_the_chains_of_smpl_are_its_legs_arms_and_head():
    chains = limb_chains(SMPL_PARENTS)
    assert [c.tolist() for c in chains] == SMPL_LIMBS
    with pytest.raises(InputError, match=r"overlap at joints \[16, 18, 20, 22\]"):
        limb_chains(SMPL_PARENTS, roots=(13, 16))  # the shoulder's chain lies inside the collar's
    with pytest.raises(InputError, match=r"overlap at joints \[16, 18, 20, 22\]"):
        limb_chains(SMPL_PARENTS, roots=(13, 1, 16))  # with another chain between them
    for roots in ((0,), (24,), (1, 30)):
        with pytest.raises(InputError, match="non-root"):
            limb_chains(SMPL_PARENTS, roots=roots)


def test_recombine_takes_whole_chains_from_their_donors():
    g = torch.Generator().manual_seed(0)
    k, chains = 6, limb_chains(SMPL_PARENTS)
    poses = torch.randn(k, 72, generator=g)
    donors = torch.randn(k, len(chains), 72, generator=g)
    take = torch.rand(k, len(chains), generator=g) < 0.5
    take[0] = False
    take[1] = True
    out = recombine_limbs(poses, donors, take, chains).reshape(k, 24, 3)
    expected = poses.reshape(k, 24, 3).clone()  # a plain loop, joint by joint
    for frame in range(k):
        for c, chain in enumerate(chains):
            if take[frame, c]:
                for joint in chain:
                    expected[frame, joint] = donors[frame, c].reshape(24, 3)[joint]
    assert torch.equal(out, expected)
    assert torch.equal(out[0], poses[0].reshape(24, 3))  # nothing taken: the frame's own pose
    assert torch.equal(out[:, [0, 3, 6, 9]], poses.reshape(k, 24, 3)[:, [0, 3, 6, 9]])  # root and spine stay
    for bad in (
        (poses, donors[:, :4], take, chains),  # a donor per chain
        (poses, donors[..., :69], take, chains),  # donors of another body
        (poses[:5], donors, take, chains),  # a take row per frame
        (poses, donors, take, chains[:4]),  # as many chains as take columns
    ):
        with pytest.raises(InputError, match="donors"):
            recombine_limbs(*bad)


def _donor_frame(clip_poses: np.ndarray, joints: np.ndarray, rotations: np.ndarray) -> np.ndarray:
    """Indices of the stored frames whose rotations of `joints` equal `rotations` (J, 3)."""
    return np.flatnonzero(np.abs(clip_poses.reshape(-1, 24, 3)[:, joints] - rotations).max(axis=(1, 2)) < 1e-6)


def test_a_recombined_dataset_poses_limbs_of_real_training_frames(toy_dataset, toy_body):
    root, inputs, _ = toy_dataset
    options = {"n_points": 64, "seed": 2, "frames_per_window": 4, "body": toy_body, "pose_offsets_fn": toy_pose_offsets}
    plain = Open4DDataset(root, "train", **options)
    mixed = Open4DDataset(root, "train", recombine=0.5, **options)
    stored = plain.clips.poses
    train_clips = set(np.flatnonzero(plain.clips.splits == "train").tolist())
    offsets = plain.clips.frame_offsets
    taken = kept = 0
    for index in range(6):
        own, new = plain[index], mixed[index]
        assert new["identity"] == own["identity"]  # the same identity and frames: only limbs change
        assert torch.equal(new["poses"][:, :3], own["poses"][:, :3])
        for frame in range(4):
            pose = new["poses"][frame].reshape(24, 3).numpy()
            for chain in limb_chains(SMPL_PARENTS):
                if np.abs(pose[chain] - own["poses"][frame].reshape(24, 3).numpy()[chain]).max() < 1e-6:
                    kept += 1
                    continue
                taken += 1
                donors = _donor_frame(stored, chain, pose[chain])  # the whole chain from one frame
                assert len(donors) >= 1
                clip = int(np.searchsorted(offsets, donors[0], side="right") - 1)
                assert clip in train_clips
        # the meshes are the recombined poses' bodies
        out = toy_body(new["betas"].expand(4, -1), new["poses"])
        assert torch.allclose(new["keypoints"][:, :24], out.joints, atol=1e-4)  # translation-free
    assert taken > 20 and kept > 20  # about half of 6 x 4 x 5 chains each way


def test_recombine_is_for_training_windows_and_recorded_in_the_cache(toy_dataset, toy_body, tmp_path):
    root, _, _ = toy_dataset
    with pytest.raises(InputError, match="training windows only"):
        Open4DDataset(root, "val", body=toy_body, pose_offsets_fn=toy_pose_offsets, recombine=0.3)
    with pytest.raises(InputError, match="probability"):
        Open4DDataset(root, "train", body=toy_body, pose_offsets_fn=toy_pose_offsets, recombine=1.5)
    out = build_frame_cache(
        root, tmp_path / "c", frames=8, points=16, seed=1, progress=False, recombine=0.4,
        body=toy_body, pose_offsets_fn=toy_pose_offsets,
    )  # fmt: skip
    assert FrameCache(out).meta["recombine"] == 0.4
