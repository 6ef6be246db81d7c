"""Classes of hostile input that used to end in a traceback or leave things behind: output
paths the system refuses, string-valued frames, frame rates that would allocate terabytes,
Ctrl-C, and the staging folders of a killed build."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from h4d.cli.main import main
from h4d.errors import InputError
from h4d.io import check_output_path, write_bytes_atomic


@pytest.mark.parametrize("where", ["/proc/h4d-test.npz", "/proc/self/h4d/x.npz", "/sys/h4d.npz"])
def test_a_path_the_system_refuses_is_an_input_error(where):
    with pytest.raises(InputError) as error:
        write_bytes_atomic(where, b"x")
    assert where.split("/")[1] in str(error.value)


def test_a_name_too_long_and_a_file_in_the_way(tmp_path):
    with pytest.raises(InputError, match="cannot write"):
        write_bytes_atomic(tmp_path / ("x" * 300) / "a.npz", b"x")
    (tmp_path / "file").write_text("keep")
    for path in (tmp_path / "file" / "a.npz", tmp_path / "file" / "deeper" / "a.npz"):
        with pytest.raises(InputError, match="it is a file"):
            check_output_path(path)
    assert (tmp_path / "file").read_text() == "keep"


def test_commands_report_refused_output_paths_without_a_traceback(tmp_path, capsys):
    clip = tmp_path / "clip.npz"
    np.savez(clip, poses=np.zeros((40, 72)), trans=np.zeros((40, 3)), mocap_framerate=30.0)
    for out in ("/proc/h4d.npz", str(tmp_path / ("y" * 300) / "m.npz")):
        assert main(["motion", "import", str(clip), "-o", out]) == 2
        err = capsys.readouterr().err
        assert "Traceback" not in err and "h4d: error:" in err, err


def test_a_string_valued_frame_is_named(tmp_path):
    from h4d.data.user_frames import load_frame

    path = tmp_path / "words.npy"
    np.save(path, np.array([["a", "b", "c"]] * 100))
    with pytest.raises(InputError, match="points must be numbers, got an array of <U1") as error:
        load_frame(path)
    assert "words.npy" in str(error.value)


@pytest.mark.parametrize("fps_in, fps_out", [(1e-9, 30.0), (120.0, 1e12), (30.0, float("inf"))])
def test_frame_rates_that_would_allocate_terabytes_are_refused_first(fps_in, fps_out):
    from h4d.motion.resample import sample_times

    with pytest.raises(InputError, match="frame"):
        sample_times(1000, fps_in, fps_out)
    assert len(sample_times(1000, 120.0, 30.0)) == 250  # (999 / 120 s at 30 fps) + 1


def test_ctrl_c_is_one_line_and_exit_code_130(monkeypatch, capsys):
    import argparse

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(
        argparse.ArgumentParser, "parse_args", lambda self, argv=None: argparse.Namespace(func=interrupted)
    )
    assert main(["body", "info"]) == 130
    assert capsys.readouterr().err.strip() == "h4d: interrupted (nothing half-written was kept)"


def test_ctrl_c_during_a_build_leaves_nothing(tmp_path):
    import signal
    import time

    out = tmp_path / "open4d"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    build = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "h4d.cli.main",
            "data",
            "build",
            "--embedded",
            "--body",
            "open-smpl-lite",
            "--points",
            "4096",  # seconds of sampling after the staging folder appears: time to interrupt it, even under load
            "--out",
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        # a test run started in the background (`cmd &`, a CI runner) ignores SIGINT, and a child
        # inherits that: give the build the default disposition, as a terminal's Ctrl-C finds it
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.time() + 120
    while not list(tmp_path.glob(".open4d.building-*")) and time.time() < deadline and build.poll() is None:
        time.sleep(0.05)
    assert build.poll() is None, "the build ended before it could be interrupted"
    build.send_signal(signal.SIGINT)
    _, err = build.communicate(timeout=120)
    assert build.returncode == 130, err
    assert err.strip().splitlines()[-1] == "h4d: interrupted (nothing half-written was kept)"
    assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == []  # neither the dataset nor its staging folder


def test_the_staging_folders_of_a_killed_build_are_removed(toy_body, tmp_path):
    from conftest import make_toy_inputs
    from h4d.data.build import BuildConfig, build_dataset, remove_stale_staging

    out = tmp_path / "open4d"
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()  # a process id that no longer runs
    stale = tmp_path / f".open4d.building-{dead.pid}"
    (stale / "points").mkdir(parents=True)
    (stale / "points" / "test.npy").write_bytes(b"x" * 1000)
    old = tmp_path / f".open4d.previous-{dead.pid}"
    old.mkdir()
    alive = tmp_path / f".open4d.building-{os.getppid()}"  # a running process's: left alone
    alive.mkdir()
    mine = tmp_path / "keep.building-1"
    mine.mkdir()  # not a staging folder of this dataset
    assert sorted(p.name for p in remove_stale_staging(out)) == sorted([stale.name, old.name])
    assert alive.exists() and mine.exists() and not stale.exists() and not old.exists()
    stale.mkdir()
    build_dataset(
        make_toy_inputs(toy_body),
        out,
        BuildConfig(n_points=16, n_val=3, eval_counts={"test": 2, "test_id": 2, "novel": None}),
    )
    assert not stale.exists() and (out / "manifest.json").is_file()
