import json

import numpy as np
import pytest
import torch

from h4d.errors import InputError
from h4d.model.lmm import LinearMotionModel
from h4d.model.lmm_plot import plot_explained_variance


def motion_windows(num_windows: int = 300, seed: int = 0) -> np.ndarray:
    """Smooth random motions: an initial pose plus a few low-frequency trajectories."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 1, 30)[None, :, None]
    start = rng.normal(0, 0.3, (num_windows, 1, 72))
    motion = sum(rng.normal(0, 0.2 / (k + 1), (num_windows, 1, 72)) * np.sin((k + 1) * np.pi * t) for k in range(4))
    return start + motion + rng.normal(0, 0.01, (num_windows, 30, 72))


@pytest.fixture(scope="module")
def windows():
    return motion_windows()


@pytest.fixture(scope="module")
def lmm(windows):
    return LinearMotionModel.fit(windows, fps=30.0, body_fingerprint="abc123")


def test_component_count_is_the_smallest_reaching_the_threshold(lmm, windows):
    for ratio, chosen, threshold in (
        (lmm.explained_variance_ratio_rot, lmm.num_rot, 0.9),
        (lmm.explained_variance_ratio_body, lmm.num_body, 0.9),
    ):
        cumulative = np.cumsum(ratio)
        assert cumulative[chosen - 1] >= threshold
        assert chosen == 1 or cumulative[chosen - 2] < threshold
    assert lmm.code_dim == lmm.num_rot + lmm.num_body
    assert lmm.explained_variance_ratio_rot.shape == (87,) and lmm.explained_variance_ratio_body.shape == (2001,)
    stricter = LinearMotionModel.fit(windows, 30.0, "abc123", threshold_rot=0.99, threshold_body=0.99)
    assert stricter.num_rot > lmm.num_rot and stricter.num_body > lmm.num_body


def test_round_trip_error_equals_discarded_variance(lmm, windows):
    """For the training windows, the mean squared reconstruction error of a PCA part is
    (W - 1) / W times the sum of its discarded covariance eigenvalues."""
    poses = torch.as_tensor(windows, dtype=torch.float32)
    c_p, c_m = lmm.project(poses)
    recon = lmm.decode(c_p, c_m)
    torch.testing.assert_close(recon[:, 0], poses[:, 0])  # frame 0 is c_p itself
    err = (recon - poses).double().numpy()[:, 1:]  # (W, 29, 72)
    w = windows.shape[0]
    for part, variance, kept in (
        (slice(0, 3), lmm.explained_variance_rot, lmm.num_rot),
        (slice(3, 72), lmm.explained_variance_body, lmm.num_body),
    ):
        measured = (err[..., part] ** 2).sum(axis=(1, 2)).mean()
        bound = (w - 1) / w * variance[kept:].sum()
        assert measured == pytest.approx(bound, rel=2e-3)
        assert bound > 0.05 * (w - 1) / w * variance.sum()  # the bound is not trivially zero here


def test_motion_in_the_span_comes_back_exactly(lmm):
    torch.manual_seed(0)
    c_p = torch.randn(4, 72) * 0.3
    c_m = torch.randn(4, lmm.code_dim)
    poses = lmm.decode(c_p, c_m)
    assert poses.shape == (4, 30, 72)
    c_p2, c_m2 = lmm.project(poses)
    torch.testing.assert_close(c_p2, c_p)
    torch.testing.assert_close(c_m2, c_m, atol=1e-4, rtol=1e-4)


def test_decode_is_differentiable_and_the_basis_is_fixed(lmm):
    c_p = torch.zeros(2, 72, requires_grad=True)
    c_m = torch.zeros(2, lmm.code_dim, requires_grad=True)
    lmm.decode(c_p, c_m)[:, 10].sum().backward()
    assert c_m.grad.abs().sum() > 0
    assert torch.allclose(c_p.grad, torch.ones_like(c_p))  # every frame is c_p + delta
    assert list(lmm.parameters()) == []
    assert {"components_rot", "components_body", "mean_rot", "mean_body"} <= set(lmm.state_dict())


def test_save_load_round_trip(lmm, tmp_path):
    path = tmp_path / "lmm.npz"
    lmm.save(path)
    loaded = LinearMotionModel.load(path, body_fingerprint="abc123")
    assert loaded.metadata() == lmm.metadata()
    np.testing.assert_array_equal(loaded.explained_variance_ratio_body, lmm.explained_variance_ratio_body)
    c_p, c_m = torch.randn(3, 72), torch.randn(3, lmm.code_dim)
    torch.testing.assert_close(loaded.decode(c_p, c_m), lmm.decode(c_p, c_m))
    with pytest.raises(InputError, match="body"):
        LinearMotionModel.load(path, body_fingerprint="other")


def test_bad_files(lmm, tmp_path):
    path = tmp_path / "lmm.npz"
    lmm.save(path)
    (tmp_path / "cut.npz").write_bytes(path.read_bytes()[:2000])
    with pytest.raises(InputError, match="cut.npz"):
        LinearMotionModel.load(tmp_path / "cut.npz")
    arrays = dict(np.load(path))
    del arrays["components_body"]
    np.savez(tmp_path / "missing.npz", **arrays)
    with pytest.raises(InputError, match="components_body"):
        LinearMotionModel.load(tmp_path / "missing.npz")
    arrays = dict(np.load(path))
    arrays["mean_rot"] = arrays["mean_rot"][:10]
    np.savez(tmp_path / "shape.npz", **arrays)
    with pytest.raises(InputError, match="rot PCA"):
        LinearMotionModel.load(tmp_path / "shape.npz")
    arrays = dict(np.load(path))
    arrays["metadata"] = np.array(json.dumps({**lmm.metadata(), "format": 99}))
    np.savez(tmp_path / "format.npz", **arrays)
    with pytest.raises(InputError, match="format"):
        LinearMotionModel.load(tmp_path / "format.npz")
    with pytest.raises(InputError, match="not found"):
        LinearMotionModel.load(tmp_path / "absent.npz")


def test_bad_inputs(lmm, windows):
    with pytest.raises(InputError, match=r"\(W, T >= 2, 72\)"):
        LinearMotionModel.fit(windows[..., :70], 30.0, "x")
    bad = windows[:10].copy()
    bad[3, 4, 5] = np.nan
    with pytest.raises(InputError, match="NaN"):
        LinearMotionModel.fit(bad, 30.0, "x")
    with pytest.raises(InputError, match="at least 2"):
        LinearMotionModel.fit(windows[:1], 30.0, "x")
    with pytest.raises(InputError, match="threshold"):
        LinearMotionModel.fit(windows, 30.0, "x", threshold_body=1.5)
    with pytest.raises(InputError, match="c_m"):
        lmm.decode(torch.zeros(2, 72), torch.zeros(2, lmm.code_dim + 1))
    with pytest.raises(InputError, match="poses"):
        lmm.project(torch.zeros(2, 29, 72))


def test_plot_writes_a_png(lmm, tmp_path):
    path = tmp_path / "plots" / "variance.png"
    plot_explained_variance(lmm, path)
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


@pytest.mark.parametrize("num_samples", [8, 50])  # fewer samples than dims (data SVD) and more (covariance)
def test_fit_pca_matches_the_covariance_eigendecomposition(num_samples):
    from h4d.model.lmm import fit_pca

    rng = np.random.default_rng(5)
    data = rng.normal(size=(num_samples, 12)) @ rng.normal(size=(12, 12))
    pca = fit_pca(lambda: iter([data[:5], data[5:]]), 12, num_samples, 0.95, "test")
    eigenvalues = np.sort(np.linalg.eigvalsh(np.cov(data.T)))[::-1]
    np.testing.assert_allclose(pca.explained_variance, np.clip(eigenvalues, 0, None), atol=1e-9 * eigenvalues[0])
    np.testing.assert_allclose(pca.mean, data.mean(0), atol=1e-12)
    np.testing.assert_allclose(pca.components @ pca.components.T, np.eye(len(pca.components)), atol=1e-9)
    # the kept components span the top eigenvectors: projecting the covariance keeps their variance
    kept = np.trace(pca.components @ np.cov(data.T) @ pca.components.T)
    assert kept == pytest.approx(eigenvalues[: len(pca.components)].sum(), rel=1e-9)


def _turn_windows(windows: np.ndarray, yaw: float) -> np.ndarray:
    """Every frame's root orientation pre-multiplied by a turn about +Y."""
    from h4d.body.rotations import axis_angle_to_matrix, matrix_to_axis_angle

    c, s = np.cos(yaw), np.sin(yaw)
    turn = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    out = windows.copy()
    out[..., :3] = matrix_to_axis_angle(turn @ axis_angle_to_matrix(windows[..., :3]))
    return out


def test_whitened_root_relative_codes(windows):
    lmm = LinearMotionModel.fit(windows, 30.0, "abc", 1.0, 1.0, whiten=True, root_relative=True)
    poses = torch.as_tensor(windows[:40], dtype=torch.float32)
    c_p, c_m = lmm.project(poses)
    # unit variance over the fitted windows (up to the 40-window sample)
    full = lmm.project(torch.as_tensor(windows, dtype=torch.float32))[1]
    assert torch.allclose(full.std(0)[:5], torch.ones(5), atol=0.02)
    # decode(project(x)) = x as rotations at threshold 1
    from h4d.body.rotations import axis_angle_to_matrix

    back = lmm.decode(c_p, c_m)
    rot = lambda p: axis_angle_to_matrix(p.reshape(*p.shape[:2], 24, 3))  # noqa: E731
    assert (rot(back) - rot(poses)).abs().max() < 1e-4
    # a turn of the whole window leaves the root-relative code unchanged, not the world one
    turned = torch.as_tensor(_turn_windows(windows[:40], 2.0), dtype=torch.float32)
    assert torch.allclose(lmm.project(turned)[1], c_m, atol=1e-3)
    world = LinearMotionModel.fit(windows, 30.0, "abc", 1.0, 1.0)
    assert not torch.allclose(world.project(turned)[1], world.project(poses)[1], atol=1e-2)


def test_options_survive_save_load(windows, tmp_path):
    lmm = LinearMotionModel.fit(windows, 30.0, "abc", 0.9, 0.9, whiten=True, root_relative=True)
    lmm.save(tmp_path / "lmm.npz")
    back = LinearMotionModel.load(tmp_path / "lmm.npz")
    assert back.whiten and back.root_relative
    poses = torch.as_tensor(windows[:4], dtype=torch.float32)
    assert torch.allclose(back.project(poses)[1], lmm.project(poses)[1], atol=1e-5)
