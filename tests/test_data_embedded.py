"""The embedded default: the shipped CMU clips and a small end-to-end build from them."""

import json

import numpy as np
import pytest
import torch

from h4d.data import store
from h4d.data.build import BuildConfig, build_dataset
from h4d.data.dataset import Open4DDataset
from h4d.data.sources import EMBEDDED_MOTION, embedded_clips, gather_inputs
from h4d.data.windows import FIRST_START, WINDOW
from h4d.errors import InputError


def test_embedded_clips_cover_every_split():
    clips = embedded_clips(30.0)
    lengths = np.array(clips.lengths())
    assert set(clips.splits) == {"train", "test", "novel"}
    assert (lengths >= FIRST_START + WINDOW).all()  # every clip yields windows
    assert 20 < lengths.sum() / 30.0 < 60  # seconds of motion: small but not trivial
    assert clips.poses.dtype == np.float32 and clips.poses.shape == (lengths.sum(), 72)
    assert np.abs(clips.poses).max() < 4 * np.pi and np.isfinite(clips.trans).all()  # unwrapped over time
    # real motion moves: every clip's joints rotate and its root travels
    for c in range(len(clips)):
        poses, trans = clips.window(c, 0, lengths[c])
        assert poses[:, 3:].std(0).max() > 0.1 and np.ptp(trans, 0).max() > 0.1, clips.names[c]
    assert EMBEDDED_MOTION.stat().st_size < 400_000
    readme = (EMBEDDED_MOTION.parent / "README.md").read_text()
    assert "obtained from mocap.cs.cmu.edu" in readme and "NSF EIA-0196217" in readme


def test_embedded_file_errors(tmp_path):
    with pytest.raises(InputError, match="fps"):
        embedded_clips(60.0)
    with pytest.raises(InputError, match="missing"):
        embedded_clips(30.0, tmp_path / "absent.npz")
    truncated = tmp_path / "t.npz"
    truncated.write_bytes(EMBEDDED_MOTION.read_bytes()[:5000])
    with pytest.raises(InputError) as err:
        embedded_clips(30.0, truncated)
    assert str(truncated) in str(err.value)
    with np.load(EMBEDDED_MOTION) as z:
        arrays = {k: z[k] for k in z.files}
    np.savez(tmp_path / "nokey.npz", **{k: v for k, v in arrays.items() if k != "trans"})
    with pytest.raises(InputError, match="trans"):
        embedded_clips(30.0, tmp_path / "nokey.npz")
    bad = dict(arrays, poses=arrays["poses"].astype(np.float32))
    bad["poses"][3, 5] = np.nan
    np.savez(tmp_path / "nan.npz", **bad)
    with pytest.raises(InputError, match="NaN"):
        embedded_clips(30.0, tmp_path / "nan.npz")
    np.savez(tmp_path / "offsets.npz", **dict(arrays, frame_offsets=arrays["frame_offsets"][:-1]))
    with pytest.raises(InputError, match="frame_offsets"):
        embedded_clips(30.0, tmp_path / "offsets.npz")


def test_embedded_build_end_to_end(tmp_path):
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        inputs = gather_inputs(None, 30.0, "open-smpl-lite")
        config = BuildConfig(n_points=128, eval_counts={"test": 3, "test_id": 2, "novel": None})
        manifest = build_dataset(inputs, tmp_path, config)
    finally:
        torch.set_num_threads(threads)
    assert manifest["source"]["kind"].startswith("embedded")
    assert manifest["counts"]["identities"] == {"train": 32, "test": 8}
    w = manifest["counts"]["windows"]
    assert w["train"] > 100 and w["val"] == 5 and w["test"] == 3 and w["test_id"] == 2 and w["novel"] >= 2
    outfits = [json.loads(o) for o in store.load_identities(tmp_path).outfits]
    assert {o["source"] for o in outfits} == {"procedural"} and all(o["suit"] for o in outfits)
    ds = Open4DDataset(tmp_path, "novel", n_points=128)
    item = ds[0]
    # clothing sits outside the naked body, by millimetres to centimetres
    gap = (item["vertices_clothed"] - item["vertices_naked"]).norm(dim=-1)
    assert 0.002 < gap.mean() < 0.05
    assert item["points"].shape == (WINDOW, 128, 3) and torch.isfinite(item["points"]).all()
