"""The Linear Motion Model where its mutation run (docs/notes/mutation.md) found the first tests
silent: the PCA's boundaries (two samples, a total variance below one, none at all, a threshold
of exactly one), the codes' scale when not whitened, defaults and format-1 files, and every
error's message and file."""

import json
import re

import numpy as np
import pytest
import torch

from h4d.errors import InputError
from h4d.model.lmm import PCA, LinearMotionModel, fit_pca


def _chunks(data: np.ndarray, size: int = 3):
    return lambda: iter([data[i : i + size] for i in range(0, len(data), size)])


def _windows(num_windows: int = 40, frames: int = 30, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 1, frames)[None, :, None]
    return rng.normal(0, 0.3, (num_windows, 1, 72)) + rng.normal(0, 0.2, (num_windows, 1, 72)) * np.sin(np.pi * t)


@pytest.fixture(scope="module")
def lmm():
    return LinearMotionModel.fit(_windows(), 30.0, "abc123")


@pytest.mark.parametrize("threshold", [0.0, -0.1, 1.0 + 1e-9])
def test_a_threshold_outside_zero_to_one_is_refused(threshold):
    data = np.random.default_rng(0).normal(size=(6, 4))
    with pytest.raises(InputError, match=re.escape(f"threshold must be in (0, 1], got {threshold}")):
        fit_pca(_chunks(data), 4, 6, threshold, "t")


def test_two_samples_have_the_unbiased_variance_on_both_paths():
    # two samples: the variance divides by 1 (N - 1), whichever path computes it
    data = np.array([[1.0], [4.0]])  # streamed covariance (2 samples > 1 dim)
    pca = fit_pca(_chunks(data, 1), 1, 2, 0.9, "t")
    np.testing.assert_allclose(pca.explained_variance, [4.5], rtol=1e-12)
    data = np.array([[1.0, 2.0, 0.0], [3.0, -2.0, 1.0]])  # SVD of the data (2 samples <= 3 dims)
    pca = fit_pca(_chunks(data, 1), 3, 2, 0.9, "t")
    np.testing.assert_allclose(pca.explained_variance, [np.cov(data.T).trace(), 0.0, 0.0], atol=1e-12)


@pytest.mark.parametrize("num_samples", [5, 40])  # the data's SVD and the streamed covariance
def test_small_and_zero_variance(num_samples):
    rng = np.random.default_rng(1)
    small = 1e-3 * rng.normal(size=(num_samples, 8))  # total variance ~1e-5, well below one
    pca = fit_pca(_chunks(small), 8, num_samples, 0.9, "t")
    assert pca.explained_variance_ratio.sum() == pytest.approx(1.0, rel=1e-12)
    # the component count does not depend on the units
    assert pca.components.shape[0] == fit_pca(_chunks(1e3 * small), 8, num_samples, 0.9, "t").components.shape[0] > 1
    assert pca.explained_variance_ratio.dtype == np.float64 and pca.explained_variance_ratio.shape == (8,)
    flat = np.tile(np.arange(-3.0, 5.0)[None], (num_samples, 1))  # no variance at all (exactly): one component, no NaN
    with np.errstate(all="raise"):
        pca = fit_pca(_chunks(flat), 8, num_samples, 0.9, "t")
    np.testing.assert_array_equal(pca.explained_variance_ratio, np.zeros(8))
    assert pca.explained_variance_ratio.shape == (8,) and pca.explained_variance_ratio.dtype == np.float64
    assert pca.components.shape == (1, 8)


def test_a_threshold_of_one_keeps_exactly_the_rank():
    rng = np.random.default_rng(2)
    data = rng.normal(size=(5, 10))  # 5 centred samples span 4 dimensions
    pca = fit_pca(_chunks(data), 10, 5, 1.0, "t")
    assert pca.components.shape == (4, 10)


def test_codes_are_the_plain_projection_when_not_whitened(lmm):
    windows = torch.as_tensor(_windows(4, seed=3), dtype=torch.float32)
    c_p, c_m = lmm.project(windows)
    deltas = (windows[:, 1:] - windows[:, :1]).double()
    rot = (deltas[..., :3].reshape(4, -1) - lmm.mean_rot.double()) @ lmm.components_rot.double().T
    body = (deltas[..., 3:].reshape(4, -1) - lmm.mean_body.double()) @ lmm.components_body.double().T
    torch.testing.assert_close(c_m.double(), torch.cat([rot, body], 1), atol=1e-5, rtol=0)
    torch.testing.assert_close(c_p, windows[:, 0])
    assert (lmm.scale_rot == 1).all() and (lmm.scale_body == 1).all()
    # the scales are derived, never stored
    assert not any(name.startswith("scale_") for name in lmm.state_dict())


def test_defaults_metadata_and_dtypes(lmm):
    fitted = LinearMotionModel.fit(_windows(4), 30.0, "fingerprint-7")  # (fitted here: mutmut maps calls to tests)
    assert not fitted.whiten and not fitted.root_relative and fitted.body_fingerprint == "fingerprint-7"
    meta = lmm.metadata()
    assert meta["num_rot"] == lmm.num_rot and meta["num_body"] == lmm.num_body
    rot, body = (
        PCA(
            np.zeros(3 * 29, np.float32),
            np.eye(3 * 29, dtype=np.float32)[:2],
            np.ones(3 * 29, np.float32),
            np.ones(3 * 29, np.float32) / 87,
        ),
        PCA(
            np.zeros(69 * 29, np.float32),
            np.eye(69 * 29, dtype=np.float32)[:3],
            np.ones(69 * 29, np.float32),
            np.ones(69 * 29, np.float32) / 2001,
        ),
    )
    model = LinearMotionModel(rot, body, 30, 30.0, "f", 0.9, 0.9, 10)
    assert not model.whiten and not model.root_relative
    for name in ("rot", "body"):
        for array in (getattr(model, f"explained_variance_{name}"), getattr(model, f"explained_variance_ratio_{name}")):
            assert array.dtype == np.float64
    # widths that do not match the window: named, both parts and the window's
    with pytest.raises(InputError, match=re.escape("PCA widths 87/6 do not match a 30-frame window (87/2001)")):
        LinearMotionModel(rot, PCA(np.zeros(6), np.eye(6)[:1], np.ones(6), np.ones(6) / 6), 30, 30.0, "f", 0.9, 0.9, 1)
    with pytest.raises(InputError, match=re.escape("PCA widths 6/2001 do not match a 30-frame window (87/2001)")):
        LinearMotionModel(PCA(np.zeros(6), np.eye(6)[:1], np.ones(6), np.ones(6) / 6), body, 30, 30.0, "f", 0.9, 0.9, 1)


def test_the_shortest_windows_and_fewest_windows_are_accepted():
    two_frames = LinearMotionModel.fit(_windows(3, frames=2), 30.0, "x")
    assert two_frames.window_length == 2 and two_frames.decode(
        torch.zeros(1, 72), torch.zeros(1, two_frames.code_dim)
    ).shape == (1, 2, 72)
    assert LinearMotionModel.fit(_windows(2), 30.0, "x").num_windows == 2
    with pytest.raises(InputError, match=re.escape("pose windows must be (W, T >= 2, 72), got (3, 1, 72)")):
        LinearMotionModel.fit(_windows(3, frames=1), 30.0, "x")
    with pytest.raises(InputError, match=re.escape("the motion PCA needs at least 2 windows, got 1")):
        LinearMotionModel.fit(_windows(1), 30.0, "x")
    bad = _windows(3)
    bad[1, 2, 3] = np.inf
    with pytest.raises(InputError, match="^pose windows contain NaN or infinite values$"):
        LinearMotionModel.fit(bad, 30.0, "x")


def test_decode_names_each_wrong_shape(lmm):
    with pytest.raises(InputError, match=re.escape("c_p must be (B, 72), got (2, 71)")):
        lmm.decode(torch.zeros(2, 71), torch.zeros(2, lmm.code_dim))
    with pytest.raises(InputError, match=re.escape("c_p must be (B, 72), got (72,)")):
        lmm.decode(torch.zeros(72), torch.zeros(2, lmm.code_dim))
    with pytest.raises(InputError, match=re.escape(f"c_m must be (2, {lmm.code_dim}), got (3, {lmm.code_dim})")):
        lmm.decode(torch.zeros(2, 72), torch.zeros(3, lmm.code_dim))


def _rewritten(lmm, tmp_path, name: str, **changes) -> "np.lib.npyio.NpzFile":
    path = tmp_path / "lmm.npz"
    lmm.save(path)
    arrays = dict(np.load(path))
    arrays.update(changes)
    out = tmp_path / name
    np.savez(out, **arrays)
    return out


def test_a_format_one_file_loads_with_both_options_off(lmm, tmp_path):
    meta = {k: v for k, v in lmm.metadata().items() if k not in ("whiten", "root_relative")} | {"format": 1}
    path = _rewritten(lmm, tmp_path, "v1.npz", metadata=np.array(json.dumps(meta)))
    back = LinearMotionModel.load(path)
    assert not back.whiten and not back.root_relative
    torch.testing.assert_close(back.components_body, lmm.components_body)


def test_every_file_error_names_the_file_and_the_problem(lmm, tmp_path):
    def refused(path, message):
        with pytest.raises(InputError, match=re.escape(f"{path}: {message}")):
            LinearMotionModel.load(path)

    meta = lmm.metadata()
    refused(
        _rewritten(lmm, tmp_path, "format.npz", metadata=np.array(json.dumps(meta | {"format": 7}))),
        "unsupported linear motion model format 7",
    )
    refused(
        _rewritten(lmm, tmp_path, "nokey.npz", metadata=np.array(json.dumps({"format": 2}))),
        "linear motion model is missing key 'window_length'",
    )
    refused(
        _rewritten(lmm, tmp_path, "json.npz", metadata=np.array("{not json")), "malformed linear motion model metadata"
    )
    refused(_rewritten(lmm, tmp_path, "mean.npz", mean_rot=np.zeros(5)), "rot PCA: components")
    ratio = np.load(tmp_path / "lmm.npz")["explained_variance_ratio_body"][:-1]
    refused(
        _rewritten(lmm, tmp_path, "ratio.npz", explained_variance_ratio_body=ratio),
        "body PCA: explained-variance arrays have the wrong length",
    )
    for key, label in (("mean", "mean"), ("components", "components"), ("explained_variance", "explained variance")):
        array = np.load(tmp_path / "lmm.npz")[f"{key}_rot"].copy()
        array.flat[0] = np.nan
        refused(_rewritten(lmm, tmp_path, f"nan_{key}.npz", **{f"{key}_rot": array}), f"rot PCA: {label} contains NaN")
    path = tmp_path / "lmm.npz"
    with pytest.raises(InputError, match=re.escape(f"{path}: fitted for body abc123, but the body model is other")):
        LinearMotionModel.load(path, body_fingerprint="other")
    (tmp_path / "cut.npz").write_bytes(path.read_bytes()[:500])
    with pytest.raises(InputError, match=re.escape(f"{tmp_path / 'cut.npz'}: cannot read linear motion model")):
        LinearMotionModel.load(tmp_path / "cut.npz")
