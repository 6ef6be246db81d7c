"""Public API on the real data: cmu_trials, load_clip, the import command, frame-rate table."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from h4d.cli.main import main
from h4d.errors import InputError
from h4d.motion import cmu_trials, load_clip
from h4d.motion.framerates import FPS_DECISIONS

from conftest import find_shared_data

# A missing folder is handled by the shared_data marker (skip here, fail under $CI).
SHARED = find_shared_data() or Path("/shared-data-not-found")
pytestmark = pytest.mark.shared_data


def test_cmu_trials_lists_manifest_with_splits():
    trials = cmu_trials(SHARED)
    assert len(trials) == 83
    trial, subject, path, split = trials[0]
    assert (trial, subject, split) == ("01_01", "01", "train") and path.is_file()
    assert {t.split for t in trials} <= {"train", "test", "novel"}
    assert all(t.path.is_file() for t in trials)


def test_load_clip_by_trial_uses_fps_table():
    clip = load_clip("87_03", SHARED)
    assert FPS_DECISIONS["87_03"][0] == 60.0
    # 247 frames at 60 fps = 4.1 s -> 124 frames at 30 fps (at 120 fps it would be 62).
    assert clip.num_frames == 124 and clip.fps == 30.0
    assert clip.poses.dtype == np.float32 and clip.poses.shape == (124, 72)
    assert clip.trial == "87_03" and clip.subject == "87"
    assert np.all(np.isfinite(clip.poses)) and np.all(np.isfinite(clip.trans))


def test_load_clip_by_path_and_unknown_trial(tmp_path):
    clip = load_clip(SHARED / "cmu/bvh/131/131_01.bvh", fps=60)
    assert clip.num_frames == 497  # 994 frames at 120 fps, no T-pose frame dropped
    with pytest.raises(InputError, match="99_99"):
        load_clip("99_99", SHARED)


def test_import_command(tmp_path):
    out = tmp_path / "m.npz"
    assert main(["motion", "import", "02_01", "-o", str(out), "--data", str(SHARED)]) == 0
    data = np.load(out)
    assert data["poses"].shape == (86, 72) and data["trans"].shape == (86, 3) and float(data["fps"]) == 30.0
    assert main(["motion", "import", str(tmp_path / "missing.bvh"), "-o", str(out)]) == 2


@pytest.mark.parametrize("fps", [0.0, -30.0, float("nan"), float("inf"), 1e9])
def test_bad_source_fps_is_refused(fps, tmp_path):
    from h4d.errors import InputError
    from h4d.motion.clips import import_motion

    with pytest.raises(InputError, match="source frame rate"):
        import_motion(tmp_path / "clip.bvh", source_fps=fps)


def test_trial_ids_from_file_names_any_padding():
    from h4d.motion.clips import trial_and_subject

    assert trial_and_subject("002_01") == ("02_01", "02")
    assert trial_and_subject("86_04") == ("86_04", "86")
    assert trial_and_subject("143_1") == ("143_01", "143")


def test_compare_command_sees_a_reframed_rig_as_the_same_motion(tmp_path, capsys):
    import json

    from h4d.motion.bvh import read_bvh, write_bvh
    from h4d.motion.reframe import random_frames, reframe

    original = SHARED / "cmu/bvh/60/60_01.bvh"
    motion = read_bvh(original)
    other = write_bvh(
        reframe(motion, random_frames(len(motion.joint_names), 9)), tmp_path / "other.bvh", reference_frame=True
    )
    table = tmp_path / "cmp.json"
    assert main(["motion", "compare", str(original), str(other), "--json", str(table)]) == 0
    rows = json.loads(table.read_text())
    assert "pelvis" in rows and len(rows) == 24
    assert max(r["median_deg"] for r in rows.values()) < 0.5
    # against another motion the table shows it
    assert main(["motion", "compare", str(original), str(SHARED / "cmu/bvh/60/60_02.bvh"), "--json", str(table)]) == 0
    assert max(r["median_deg"] for r in json.loads(table.read_text()).values()) > 10
    assert main(["motion", "compare", str(original), str(other), "--offset", "-1"]) == 2
    capsys.readouterr()
    assert main(["motion", "compare", str(original), str(other), "--offset", "999999"]) == 2  # past b's end
    assert "skips all of b's" in capsys.readouterr().err


def test_show_command_renders_an_imported_clip(tmp_path):
    clip = tmp_path / "m.npz"
    assert main(["motion", "import", "02_01", "-o", str(clip), "--data", str(SHARED)]) == 0
    png = tmp_path / "strip.png"
    assert main(["motion", "show", str(clip), "-o", str(png), "--frames", "3"]) == 0
    import matplotlib.image as mpimg

    image = mpimg.imread(png)
    assert image.shape[0] > 100 and image.shape[1] > 300
    assert image[..., :3].std() > 0.05  # bodies drawn, not a blank canvas
    np.savez(tmp_path / "bad.npz", poses=np.zeros((5, 69)), trans=np.zeros((5, 3)))
    assert main(["motion", "show", str(tmp_path / "bad.npz"), "-o", str(png)]) == 2


def test_import_command_reference_options(tmp_path, capsys):
    bvh = SHARED / "cmu/bvh/60/60_01.bvh"
    out = tmp_path / "m.npz"
    assert main(["motion", "import", str(bvh), "-o", str(out), "--reference", "infer"]) == 0
    inferred = np.load(out)["poses"]
    assert main(["motion", "import", str(bvh), "-o", str(out), "--reference-frame", "0"]) == 0
    assert "frame 0 is the T-pose (asked)" in str(np.load(out)["notes"])
    assert main(["motion", "import", str(bvh), "-o", str(out)]) == 0
    assert np.load(out)["poses"].shape[0] < inferred.shape[0] + 1
    assert main(["motion", "import", str(bvh), "-o", str(out), "--tpose", str(tmp_path / "none.bvh")]) == 2
    # argparse refuses a choice it does not know
    assert main(["motion", "import", str(bvh), "-o", str(out), "--reference", "guess"]) == 2
