"""`h4d.motion.check` and `h4d.motion.report` on real clips: the verification numbers of a
clean trial, its judgement, and the markdown report of the results."""

from __future__ import annotations

import numpy as np
import pytest

from h4d.motion.check import TrialCheck, _judge, check_all
from h4d.motion.report import render, write_report


@pytest.fixture(scope="module")
def checked(shared_data_root):
    from h4d.motion.clips import cmu_trials

    entries = cmu_trials(shared_data_root)
    shortest_asf = min((e for e in entries if e.format.startswith("asf")), key=lambda e: e.path.stat().st_size)
    shortest_bvh = min((e for e in entries if e.format == "bvh"), key=lambda e: e.path.stat().st_size)
    return check_all(shared_data_root, 30.0, [shortest_asf.trial, shortest_bvh.trial])


@pytest.mark.shared_data
def test_real_trials_import_and_follow_their_source(checked):
    assert len(checked) == 2
    for result in checked:
        assert result.error is None and not result.nan
        assert result.frames_out > 30 and result.fps_in > 0
        aimed = [v[0] for k, v in result.bone_error.items() if k in result.aimed]
        assert aimed and max(aimed) < 2.0  # aimed bones point where the source bones point (degrees)
        assert 0.0 <= result.contact_frac <= 1.0
        assert result.knee_back_frac < 0.05


@pytest.mark.shared_data
def test_report_lists_every_trial(checked, tmp_path):
    text = render(checked, 30.0)
    for result in checked:
        assert result.trial in text
    path = tmp_path / "motion.md"
    write_report(checked, path, 30.0)
    assert path.read_text() == text


def test_judge_names_each_problem():
    bad = TrialCheck("99_01", "99", "train", "bvh")
    bad.nan = True
    bad.knee_back_frac = 0.2
    bad.sunk_frac = 0.5
    bad.slide_source, bad.slide_target = 0.05, 0.5
    _judge(bad)
    joined = " | ".join(bad.problems)
    for expected in ("NaN", "knee bends backwards", "below ground", "slide"):
        assert expected in joined, joined
    good = TrialCheck("99_02", "99", "train", "bvh")
    good.slide_source, good.slide_target, good.height_p95 = 0.1, 0.1, 0.01
    _judge(good)
    assert good.problems == []
    assert np.isnan(good.cadence)


@pytest.mark.shared_data
def test_unknown_trials_are_an_error_not_zero_trials(shared_data_root, capsys):
    from h4d.cli.main import main
    from h4d.errors import InputError

    with pytest.raises(InputError, match="no such trial.*99_99"):
        check_all(shared_data_root, 30.0, ["99_99"])
    assert main(["motion", "check", "--data", str(shared_data_root), "--trials", "01_01", "99_99"]) == 2
    err = capsys.readouterr().err
    assert "99_99" in err and "01_01" not in err.split("e.g.")[0]  # only the unknown one is named
