"""Hostile inputs for every reader, generated here (no committed binaries): truncations,
flipped bytes, garbage, empty files, wrong types. Each must either load or raise an
H4DError naming the file; a bare traceback (any other exception) fails the test."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest

from h4d.errors import H4DError

from conftest import find_shared_data

SHARED = find_shared_data()


def _mutations(data: bytes, seed: int, count: int = 12) -> list[tuple[str, bytes]]:
    rng = np.random.default_rng(seed)
    out = [
        ("empty", b""),
        ("garbage", rng.bytes(min(len(data), 4096) or 64)),
        ("half", data[: len(data) // 2]),
        ("last byte gone", data[:-1]),
        ("nul", data.replace(b"\n", b"\x00", 3)),
    ]
    for i in range(count):
        flipped = bytearray(data)
        for at in rng.integers(0, len(data), size=1 + i % 4):
            flipped[at] ^= 1 << int(rng.integers(0, 8))
        out.append((f"flip {i}", bytes(flipped)))
        cut = int(rng.integers(1, max(len(data), 2)))
        out.append((f"cut {i}", data[:cut]))
    return out


def _check(read, path: Path) -> None:
    try:
        read(path)
    except H4DError as exc:
        assert str(path) in str(exc) or path.name in str(exc), f"error does not name the file: {exc}"
    except Exception as exc:  # noqa: BLE001 - the point of the test
        pytest.fail(f"{path.name}: bare {type(exc).__name__}: {exc}")


def _npz_bytes(**arrays) -> bytes:
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def _small_bvh() -> bytes:
    from test_motion_readers import TINY_BVH

    return TINY_BVH.encode()


CASES = {
    "bvh": (
        lambda: _small_bvh(),
        ".bvh",
        lambda p: __import__("h4d.motion.bvh", fromlist=["read_bvh"]).read_bvh(p, tpose_frame=False),
    ),
    "amass": (
        lambda: _npz_bytes(poses=np.zeros((3, 72)), trans=np.zeros((3, 3)), mocap_framerate=np.array(60.0)),
        ".npz",
        lambda p: __import__("h4d.motion.smpl_sources", fromlist=["read_amass"]).read_amass(p),
    ),
    "frame npy": (
        lambda: _npy_bytes(np.random.default_rng(0).normal(size=(50, 3))),
        ".npy",
        lambda p: __import__("h4d.data.user_frames", fromlist=["load_frame"]).load_frame(p),
    ),
    "frame ply": (
        lambda: _ply_bytes(),
        ".ply",
        lambda p: __import__("h4d.data.user_frames", fromlist=["load_frame"]).load_frame(p),
    ),
    "frame obj": (
        lambda: _obj_bytes(),
        ".obj",
        lambda p: __import__("h4d.data.user_frames", fromlist=["load_frame"]).load_frame(p, 64),
    ),
    "pose prior": (
        lambda: _npz_bytes(mean=np.zeros(69), precision=np.eye(69), count=np.int64(100)),
        ".npz",
        lambda p: __import__("h4d.fit.prior", fromlist=["GaussianPosePrior"]).GaussianPosePrior.load(p),
    ),
}


def _npy_bytes(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, array)
    return buffer.getvalue()


def _ply_bytes() -> bytes:
    import trimesh

    return trimesh.PointCloud(np.random.default_rng(1).normal(size=(40, 3))).export(file_type="ply")


def _obj_bytes() -> bytes:
    import trimesh

    return trimesh.creation.box().export(file_type="obj").encode()


@pytest.mark.parametrize("kind", sorted(CASES))
def test_every_mutation_is_a_clear_error_or_loads(kind, tmp_path):
    make, suffix, read = CASES[kind]
    data = make()
    _check(read, _write(tmp_path / f"ok{suffix}", data))  # the intact file loads
    for i, (label, mutated) in enumerate(_mutations(data, seed=len(kind))):
        _check(read, _write(tmp_path / f"m{i}{suffix}", mutated))


def _write(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


@pytest.mark.shared_data
@pytest.mark.parametrize("reader", ["bvh", "asf", "amc"])
def test_real_cmu_files_mutated(reader, tmp_path):
    from h4d.motion.asfamc import read_amc, read_asf
    from h4d.motion.bvh import read_bvh

    cmu = SHARED / "cmu"
    if reader == "bvh":
        source = next(iter(sorted((cmu / "bvh").rglob("*.bvh"))))
        lines = source.read_bytes().splitlines(keepends=True)
        data = b"".join(lines[:400])  # the hierarchy and some frames
        read = lambda p: read_bvh(p)  # noqa: E731
    else:
        asf = next(iter(sorted((cmu / "asfamc").rglob("*.asf"))))
        amc = sorted(asf.parent.glob("*.amc"))[0]
        if reader == "asf":
            data, read = asf.read_bytes(), read_asf
        else:
            data = b"".join(amc.read_bytes().splitlines(keepends=True)[:300])
            read = lambda p: read_amc(p, asf)  # noqa: E731
    suffix = {"bvh": ".bvh", "asf": ".asf", "amc": ".amc"}[reader]
    for i, (label, mutated) in enumerate(_mutations(data, seed=7, count=10)):
        _check(read, _write(tmp_path / f"m{i}{suffix}", mutated))


def test_body_files_mutated(tmp_path):
    from h4d.body.model import BodyModel
    from h4d.paths import packaged

    data = packaged("body", "assets", "open-smpl-lite.npz").read_bytes()
    for i, (label, mutated) in enumerate(_mutations(data, seed=3, count=6)):
        _check(BodyModel.load, _write(tmp_path / f"b{i}.npz", mutated))


def test_checkpoints_mutated(tmp_path):
    from h4d.model.checkpoint import load_trained_model
    from h4d.paths import shipped_checkpoint

    shipped = shipped_checkpoint()
    if shipped is None:
        pytest.skip("no shipped checkpoint")
    data = shipped.read_bytes()
    rng = np.random.default_rng(5)
    cases = [("half", data[: len(data) // 2]), ("garbage", rng.bytes(4096)), ("empty", b"")]
    flipped = bytearray(data)
    flipped[len(data) // 2] ^= 0x10  # inside the weights: the checksum must catch it
    cases.append(("flip", bytes(flipped)))
    for i, (label, mutated) in enumerate(cases):
        path = _write(tmp_path / f"c{i}.pt", mutated)
        with pytest.raises(H4DError) as err:
            load_trained_model(path)
        assert path.name in str(err.value), label
