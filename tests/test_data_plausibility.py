"""Frames that cannot be a person are refused (or, inside a sequence, made missing) with the reason."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from h4d.body.model import BodyModel
from h4d.data.plausibility import person_problem, screen_frames
from h4d.errors import InputError


@pytest.fixture(scope="module")
def person():
    body = BodyModel.load("open-smpl-lite")
    with torch.no_grad():
        vertices = body(torch.zeros(1, body.num_betas), torch.zeros(1, 72)).vertices[0].numpy()
    return vertices + np.array([2.0, 0.9, -1.0], np.float32)  # anywhere in the room


def _finite_rows(points):
    return points[np.isfinite(points).all(1)]


def test_a_person_in_metres_passes(person):
    assert person_problem(person) is None
    assert person_problem(person[::4]) is None  # sparse, still a person
    top = person[person[:, 1] > np.median(person[:, 1])]
    assert person_problem(top) is None  # half a body (a partial view)


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda p: p[:1], "1 distinct point"),
        (lambda p: p[:2], "2 distinct point"),
        (lambda p: np.repeat(p[:1], 8192, 0), "1 distinct point"),
        (lambda p: (p - p.mean(0)) * 0.001, "mm across: too small"),
        (lambda p: p * 100, "looks like centimetres (scale the points by 0.01)"),
        (lambda p: p * 1000, "looks like millimetres (scale the points by 0.001)"),
        (lambda p: p / 0.0254, "looks like inches (scale the points by 0.0254)"),
        (lambda p: p * 1e6, "too large to be a person"),
        (lambda p: _finite_rows(p.astype(np.float32).byteswap().view(np.float32)), "wrong byte order"),
    ],
)
def test_what_cannot_be_a_person_is_named(person, make, message):
    problem = person_problem(make(person))
    assert problem is not None and message in problem, problem


def test_a_bad_frame_inside_a_sequence_becomes_missing(person):
    frames = [person, person[:2], person * 100, person]
    names = ["a.npy", "b.npy", "c.npy", "d.npy"]
    warnings = []
    screened = screen_frames(frames, names, "folder", warn=warnings.append)
    assert [f is None for f in screened] == [False, True, True, False]
    assert screened[0] is person and screened[3] is person
    assert len(warnings) == 2 and warnings[0].startswith("b.npy: 2 distinct") and "c.npy" in warnings[1]
    assert all("treated as a missing frame" in w for w in warnings)
    assert screen_frames([None, person], ["x", "y"], warn=warnings.append)[0] is None  # already missing: no warning
    assert len(warnings) == 2


def test_a_sequence_with_no_person_is_an_error(person):
    with pytest.raises(InputError, match=r"a.npy \(and the other 1 frame\(s\)\): .*scale the points by 0.01"):
        screen_frames([person * 100, person * 100], ["a.npy", "b.npy"], "folder", warn=lambda m: None)


def test_the_commands_refuse_a_cloud_in_centimetres(person, tmp_path, capsys):
    from h4d.cli.main import main
    from h4d.paths import shipped_checkpoint

    if shipped_checkpoint() is None:
        pytest.skip("no shipped checkpoint")
    folder = tmp_path / "scans"
    folder.mkdir()
    for t in range(3):
        np.save(folder / f"f_{t}.npy", person * 100)
    out = tmp_path / "out"
    for command in ("reconstruct", "fit", "complete", "predict"):
        assert main([command, str(folder), "-o", str(out)]) == 2
        err = capsys.readouterr().err
        assert "scale the points by 0.01" in err and str(folder) in err, err
    assert not out.exists()  # nothing written


def test_a_byte_swapped_file_is_named_as_such(person, tmp_path):
    from h4d.data.user_frames import load_frame

    path = tmp_path / "swapped.npy"
    np.save(path, person.astype(np.float32).byteswap().view(np.float32))  # NaNs among the swapped values
    with pytest.raises(InputError, match="wrong byte order"):
        load_frame(path)
