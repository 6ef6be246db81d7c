"""AMASS and CAPE readers on synthetic files."""

from __future__ import annotations

import numpy as np
import pytest

from h4d.body.rotations import axis_angle_to_matrix
from h4d.errors import InputError
from h4d.motion.retarget import retarget
from h4d.motion.smpl_sources import read_amass, read_cape

REST = np.zeros((24, 3))
REST[0] = [0.0, 0.1, 0.0]


def test_amass_z_up_to_y_up(tmp_path):
    t = 3
    poses = np.zeros((t, 156))
    poses[:, 3 * 4] = 0.5  # left knee about X
    poses[:, 66:] = 0.3  # SMPL-H fingers: dropped
    trans = np.array([[0.0, 2.0, 1.0]] * t)  # Z up: 1 m up, 2 m along +Y
    np.savez(tmp_path / "a.npz", poses=poses, trans=trans, betas=np.zeros(16), mocap_framerate=np.array(120.0))
    m = read_amass(tmp_path / "a.npz", pelvis=np.zeros(3))
    assert m.fps == 120.0 and m.num_frames == t
    out = retarget(m, REST)
    aa = out.poses.reshape(t, 24, 3)
    np.testing.assert_allclose(aa[:, 4], [[0.5, 0, 0]] * t, atol=1e-9)
    np.testing.assert_allclose(aa[:, 22:], 0, atol=1e-12)
    # Global orientation gains the -90 deg turn about X; "up" (Z) becomes Y.
    np.testing.assert_allclose(aa[0, 0], [-np.pi / 2, 0, 0], atol=1e-9)
    np.testing.assert_allclose(out.trans[0], [0.0, 1.0, -2.0], atol=1e-12)


def test_amass_rotates_about_the_pelvis(tmp_path):
    np.savez(tmp_path / "a.npz", poses=np.zeros((1, 72)), trans=np.zeros((1, 3)), mocap_framerate=60)
    p = np.array([0.0, 0.0, 0.2])
    m = read_amass(tmp_path / "a.npz", pelvis=p)
    # Pelvis world = R (p + t) must equal p + trans'.
    np.testing.assert_allclose(m.root_translation[0] + p, [0.0, 0.2, 0.0], atol=1e-12)


def test_amass_errors(tmp_path):
    np.savez(tmp_path / "a.npz", poses=np.zeros((2, 72)), mocap_framerate=60)
    with pytest.raises(InputError, match="trans"):
        read_amass(tmp_path / "a.npz")
    np.savez(tmp_path / "b.npz", poses=np.zeros((2, 50)), trans=np.zeros((2, 3)), mocap_framerate=60)
    with pytest.raises(InputError, match="poses"):
        read_amass(tmp_path / "b.npz")
    poses = np.zeros((2, 72))
    poses[1, 5] = np.nan
    np.savez(tmp_path / "c.npz", poses=poses, trans=np.zeros((2, 3)), mocap_framerate=60)
    with pytest.raises(InputError, match="NaN"):
        read_amass(tmp_path / "c.npz")
    (tmp_path / "d.npz").write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(InputError, match="cannot read"):
        read_amass(tmp_path / "d.npz")


def test_cape_folder(tmp_path):
    rng = np.random.default_rng(0)
    poses = rng.normal(scale=0.3, size=(4, 72))
    for i, pose in enumerate(poses):
        np.savez(
            tmp_path / f"seq.{i:06d}.npz",
            pose=pose,
            transl=np.array([i, 0.0, 0.0]),
            v_posed=np.zeros((10, 3)),
            v_cano=np.zeros((10, 3)),
        )
    m = read_cape(tmp_path)
    assert m.fps == 60.0 and m.num_frames == 4
    out = retarget(m, REST)
    np.testing.assert_allclose(
        axis_angle_to_matrix(out.poses.reshape(4, 24, 3)), axis_angle_to_matrix(poses.reshape(4, 24, 3)), atol=1e-9
    )
    np.testing.assert_allclose(out.trans[:, 0], np.arange(4))
    np.savez(tmp_path / "seq.000009.npz", pose=np.zeros(72))
    with pytest.raises(InputError, match="transl"):
        read_cape(tmp_path)


@pytest.mark.parametrize(
    "poses", [np.zeros((10, 69)), np.zeros((10, 75)), np.zeros(10), np.array("abc")], ids=["69", "75", "1-d", "string"]
)
def test_amass_pose_widths_other_than_smpl_families_are_refused(tmp_path, poses):
    path = tmp_path / "bad.npz"
    np.savez(path, poses=poses, trans=np.zeros((10, 3)), mocap_framerate=np.array(60.0))
    with pytest.raises(InputError, match="'poses' must"):
        read_amass(path)


@pytest.mark.parametrize(
    "rate,match",
    [
        (np.array("fast"), "one number"),
        (np.zeros(0), "one number"),
        (np.array(-30.0), "positive"),
        (np.array(np.nan), "positive"),
    ],
)
def test_amass_frame_rates_that_are_not_a_rate(tmp_path, rate, match):
    np.savez(tmp_path / "r.npz", poses=np.zeros((2, 72)), trans=np.zeros((2, 3)), mocap_framerate=rate)
    with pytest.raises(InputError, match=match) as err:
        read_amass(tmp_path / "r.npz")
    assert "r.npz" in str(err.value)


@pytest.mark.parametrize(
    "where, value, match",
    [
        ("poses", 1e30, r"frame 1, joint 3: a rotation of 1e\+30 rad"),
        ("poses", 40.0, "not axis-angle radians"),
        ("trans", 1e6, "frame 1: a translation of 1e\\+06 m"),
    ],
)
def test_amass_values_no_capture_has_are_refused(tmp_path, where, value, match):
    arrays = {"poses": np.zeros((3, 72)), "trans": np.zeros((3, 3))}
    arrays[where][1, 9 if where == "poses" else 0] = value
    np.savez(tmp_path / "a.npz", mocap_framerate=60, **arrays)
    with pytest.raises(InputError, match=match):
        read_amass(tmp_path / "a.npz")
    arrays = {"poses": np.zeros((3, 72)), "trans": np.zeros((3, 3))}
    arrays["poses"][1, 9] = 3 * np.pi  # an unwrapped angle beyond pi is a real file's, and fine
    np.savez(tmp_path / "b.npz", mocap_framerate=60, **arrays)
    assert read_amass(tmp_path / "b.npz").num_frames == 3
