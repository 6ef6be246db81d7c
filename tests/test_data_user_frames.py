"""A user's folder of frames: formats, natural order, clear errors."""

import numpy as np
import pytest
import trimesh

from h4d.data.user_frames import load_frame, load_frames
from h4d.errors import InputError


def test_formats_and_natural_order(tmp_path):
    rng = np.random.default_rng(0)
    cloud = rng.normal(size=(100, 3))
    np.save(tmp_path / "frame10.npy", cloud)
    np.savez(tmp_path / "frame2.npz", points=cloud[:50])
    box = trimesh.creation.box()
    box.export(tmp_path / "frame1.obj")
    trimesh.PointCloud(cloud[:70]).export(tmp_path / "frame3.ply")
    (tmp_path / "notes.txt").write_text("ignored")
    frames, names = load_frames(tmp_path, points_per_mesh=500)
    assert names == ["frame1.obj", "frame2.npz", "frame3.ply", "frame10.npy"]
    assert [len(f) for f in frames] == [500, 50, 70, 100]  # the mesh sampled, clouds as they are
    assert np.abs(frames[0]).max() <= 0.5 + 1e-6  # points on the unit box
    np.testing.assert_allclose(frames[3], cloud, rtol=1e-6)


@pytest.mark.parametrize(
    "name,content,match",
    [
        ("empty.npy", np.zeros((0, 3)), "no points"),
        ("nan.npy", np.full((5, 3), np.nan), "NaN"),
        ("flat.npy", np.zeros((5, 2)), r"\(N, 3\)"),
    ],
)
def test_bad_frames_name_the_file(tmp_path, name, content, match):
    np.save(tmp_path / name, content)
    with pytest.raises(InputError, match=match) as err:
        load_frame(tmp_path / name)
    assert name in str(err.value)


def test_corrupt_and_missing(tmp_path):
    (tmp_path / "broken.ply").write_bytes(b"ply\nformat ascii 1.0\nelement vertex 5\n")
    with pytest.raises(InputError, match="broken.ply"):
        load_frame(tmp_path / "broken.ply")
    (tmp_path / "sub").mkdir()
    with pytest.raises(InputError, match="no frame files"):
        load_frames(tmp_path / "sub")
    with pytest.raises(InputError, match="not a folder"):
        load_frames(tmp_path / "missing")
