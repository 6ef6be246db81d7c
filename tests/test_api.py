"""The Python API (h4d.api, exported from `h4d`): the shipped model loads from where the
package is, encode/decode/reconstruct give what the CLI gives, and bad input is a clear error."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import h4d
from h4d.errors import InputError
from h4d.paths import shipped_checkpoint

pytestmark = pytest.mark.skipif(shipped_checkpoint() is None, reason="no shipped checkpoint")


@pytest.fixture(scope="module")
def model():
    return h4d.load_model()


@pytest.fixture(scope="module")
def walk():
    """30 frames of a body swinging its hips, placed at (1, 0.9, -2): (N, 3) clouds, metres."""
    import torch

    body = h4d.BodyModel.load("open-smpl")
    poses = torch.zeros(30, 72)
    poses[:, 3] = 0.5 * torch.sin(torch.arange(30) / 4.0)
    poses[:, 6] = -poses[:, 3]
    with torch.no_grad():
        out = body(torch.zeros(30, 10), poses, transl=torch.tensor([[1.0, 0.9, -2.0]]).expand(30, 3) + 0.0)
    import trimesh

    # area-uniform surface samples, as a scan gives (a subset of vertices is far denser on the
    # head and hands than anything the model was trained on)
    faces = body.faces.numpy()
    frames = [
        np.asarray(trimesh.Trimesh(v, faces, process=False).sample(3000, seed=t))
        for t, v in enumerate(out.vertices.numpy())
    ]
    return frames, out.joints.numpy()[:, :24]


def test_import_h4d_does_not_import_torch():
    code = "import sys, h4d; assert 'torch' not in sys.modules; print(sorted(h4d.__all__)[:3])"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).returncode == 0


def test_the_shipped_model_loads_with_its_stage_and_points(model):
    assert model.checkpoint == shipped_checkpoint() and model.checkpoint.is_file()
    assert model.num_frames == 30 and model.n_points > 0 and model.stage in (1, 2)
    assert not model.network.training


def test_encode_then_decode_gives_the_window_of_bodies(model, walk):
    frames, _ = walk
    points = np.stack([f[: model.n_points] for f in frames]) - frames[0].mean(0)
    codes = model.encode(points)
    assert codes.c_s.shape == (1, 10) and codes.c_p.shape == (1, 72)
    bodies = model.decode(codes)
    assert bodies.vertices_naked.shape == (1, 30, 6890, 3) and bodies.joints.shape == (1, 30, 24, 3)
    with pytest.raises(InputError, match=r"points must be \(30, N, 3\)"):
        model.encode(points[:10])


def test_reconstruct_follows_the_body_and_equals_the_cli(model, walk, tmp_path):
    frames, joints = walk
    result = h4d.reconstruct(frames, model, progress=False)
    assert isinstance(result, h4d.Reconstruction) and result.vertices_clothed.shape == (30, 6890, 3)
    # the body stands at (1, 0.9, -2) (pelvis): the reconstruction follows it (2 m off without the
    # translation) and its pose (a body turned around or collapsed is > 0.4 m off relative to the pelvis)
    pelvis_error = np.linalg.norm(result.keypoints[:, 0] - joints[:, 0], axis=-1)
    relative = (result.keypoints[:, :24] - result.keypoints[:, :1]) - (joints - joints[:, :1])
    assert pelvis_error.mean() < 0.2, pelvis_error
    assert np.linalg.norm(relative, axis=-1).mean() < 0.15
    # (float32 files, not float64 arrays: the fit is not stable to the last bit of its input; RESULTS.md "Known limits")
    folder = tmp_path / "walk"
    folder.mkdir()
    for t, f in enumerate(frames):
        np.save(folder / f"f_{t:03d}.npy", f)
    from h4d.cli.main import main

    assert (
        main(["reconstruct", str(folder), "-o", str(tmp_path / "out"), "--no-meshes", "--points-per-mesh", "3000"]) == 0
    )
    same_input = h4d.reconstruct(
        [f.astype(np.float32) for f in frames], model, progress=False
    )  # as the files hold them
    with np.load(tmp_path / "out" / "result.npz") as cli:  # the same frames read from files: the same result
        np.testing.assert_allclose(cli["vertices_clothed"], same_input.vertices_clothed, atol=1e-5)
        np.testing.assert_allclose(cli["poses"], same_input.poses, atol=1e-5)


def test_bad_frames_and_options_are_clear_errors(model, walk):
    frames, _ = walk
    with pytest.raises(InputError, match=r"frame_0001: points must be \(N, 3\)"):
        h4d.load_frames([frames[0], frames[1][:, :2]])
    with pytest.raises(InputError, match="frame_0000: points contain NaN"):
        h4d.load_frames([np.full((100, 3), np.nan)])
    with pytest.raises(InputError, match="every frame is None"):
        h4d.load_frames([None, None])
    with pytest.raises(InputError, match="looks like centimetres"):
        h4d.load_frames([f * 100 for f in frames[:3]])
    screened, names = h4d.load_frames([frames[0], frames[1] * 100, frames[2]])
    assert screened[1] is None and screened[0] is not None and names[1] == "frame_0001"  # a missing frame
    with pytest.raises(InputError, match="refine must be one of"):
        h4d.reconstruct(frames, model, refine="slow")
    with pytest.raises(InputError, match="protocol must be"):
        h4d.autodecode(frames, model, protocol="none")
    for future in (0, 21, -1):
        with pytest.raises(InputError, match="future frames must fit one 30-frame window"):
            h4d.predict(frames[:10], future, model)


def test_a_missing_shipped_model_is_an_error_with_the_fix(monkeypatch):
    import h4d.paths

    monkeypatch.setattr(h4d.paths, "shipped_checkpoint", lambda: None)
    with pytest.raises(InputError, match="reinstall h4d or pass a checkpoint file"):
        h4d.load_model()


def test_one_sided_frames_are_reconstructed_as_partial(model, walk, monkeypatch):
    """h4d.reconstruct(one_sided=True) hands the frames on as partial (one-sided) input, what the
    model's one-sided estimator and the observed-to-surface fit key on; by default they are whole."""
    import h4d.apps.reconstruct as rec

    calls = []

    def recording(*args, **kwargs):
        calls.append(kwargs["partial"])
        return "done"

    monkeypatch.setattr(rec, "reconstruct", recording)
    frames, _ = walk
    assert h4d.reconstruct(frames, model, one_sided=True, progress=False) == "done"
    assert h4d.reconstruct(frames, model, progress=False) == "done"
    assert calls == [True, False]
