"""Files h4d writes record the h4d that wrote them; a format this h4d does not read is refused
with both versions named, and files from before the record (0.3.0 and earlier) still load."""

import json
import shutil

import pytest
import torch

import h4d
from h4d.data.frame_cache import FrameCache
from h4d.data.store import load_manifest
from h4d.errors import CheckpointError, InputError
from h4d.model.checkpoint import load_checkpoint, save_checkpoint


@pytest.fixture
def checkpoint(toy_model, tmp_path):
    path = tmp_path / "model.pt"
    save_checkpoint(path, toy_model, None, stage=1, step=3, config={"model": {}}, body_name="toy")
    return path


def _rewrite(path, **changes):
    payload = torch.load(path, map_location="cpu", weights_only=True)
    for key, value in changes.items():
        if value is None:
            payload.pop(key, None)
        else:
            payload[key] = value
    torch.save(payload, path)


def test_a_checkpoint_records_its_writer_and_an_older_one_still_loads(checkpoint):
    assert load_checkpoint(checkpoint)["h4d_version"] == h4d.__version__
    _rewrite(checkpoint, h4d_version=None)  # as 0.3.0 and earlier wrote them
    assert load_checkpoint(checkpoint)["step"] == 3


@pytest.mark.parametrize("writer, named", [("9.1.0", "written by h4d 9.1.0"), (None, "0.3.0 or earlier")])
def test_a_checkpoint_of_another_format_names_both_versions(checkpoint, writer, named):
    _rewrite(checkpoint, format=7, h4d_version=writer)
    with pytest.raises(CheckpointError) as error:
        load_checkpoint(checkpoint)
    message = str(error.value)
    assert str(checkpoint) in message and "format 7" in message and named in message
    assert f"this h4d ({h4d.__version__}) reads format 1" in message


def test_a_dataset_of_another_format_names_both_versions(toy_dataset, tmp_path):
    root = tmp_path / "open4d"
    shutil.copytree(toy_dataset[0], root)
    manifest = json.loads((root / "manifest.json").read_text())
    assert manifest["h4d_version"] == h4d.__version__  # the build records it
    manifest.update(format_version=5, h4d_version="8.0.0")
    (root / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(InputError) as error:
        load_manifest(root)
    message = str(error.value)
    assert "manifest.json" in message and "format_version 5" in message and "written by h4d 8.0.0" in message
    assert "h4d data build" in message


def test_a_frame_cache_of_another_version_names_both(tmp_path):
    (tmp_path / "cache.json").write_text(json.dumps({"version": 4, "h4d_version": "7.2.0", "frames": 1}))
    with pytest.raises(InputError) as error:
        FrameCache(tmp_path)
    message = str(error.value)
    assert "frame cache version 4" in message and "written by h4d 7.2.0" in message
    assert f"this h4d ({h4d.__version__}) reads version 1" in message and "h4d landmarks cache" in message


def test_a_landmark_checkpoint_of_another_version_names_both(tmp_path):
    from h4d.train.landmarks import load_landmark_net

    path = tmp_path / "lm.pt"
    torch.save({"kind": "h4d-landmarks", "version": 3}, path)
    with pytest.raises(InputError) as error:
        load_landmark_net(path)
    message = str(error.value)
    assert str(path) in message and "version 3" in message and "0.3.0 or earlier" in message
