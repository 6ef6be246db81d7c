"""Shared test helpers: the `shared_data` marker and the `shared_data_root` fixture.

Tests marked `@pytest.mark.shared_data` need the real data folder (CMU mocap, MakeHuman
assets): `$H4D_SHARED_DATA`, else `../shared/data` beside the repository. Without it they
are skipped with the reason, except when `$CI` is set: there a missing folder fails them,
so a CI run can never pass by silently skipping the real-data tests.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
# run the tests against this checkout even when the package is not pip-installed
if str(REPO_ROOT / "src") not in sys.path:
    sys.path.insert(0, str(REPO_ROOT / "src"))


def wheel_bin() -> Path | None:
    """$H4D_WHEEL_BIN: the bin/ folder of a clean virtualenv with the built wheel installed
    (scripts/wheel_check.sh). Tests that run h4d as a user does (the examples, `h4d run`) then
    run that installation's `python` and `h4d` instead of this checkout's."""
    env = os.environ.get("H4D_WHEEL_BIN")
    return Path(env) if env else None


def find_shared_data() -> Path | None:
    env = os.environ.get("H4D_SHARED_DATA")
    # an explicit $H4D_SHARED_DATA is the only candidate: a typo must not fall back silently
    candidates = [Path(env)] if env else [REPO_ROOT.parent / "shared" / "data", Path.cwd().parent / "shared" / "data"]
    for path in candidates:
        if path.is_dir():
            return path.resolve()
    return None


def _missing_reason() -> str:
    env = os.environ.get("H4D_SHARED_DATA")
    where = f"$H4D_SHARED_DATA={env}" if env else f"{REPO_ROOT.parent / 'shared' / 'data'}"
    return f"shared data not found ({where}); set H4D_SHARED_DATA to run these tests"


# The modules that take longest (minutes each) run first: with `pytest -n 2` (scripts/test.sh)
# one worker starts on them while the other takes the rest, so both finish together.
LONGEST_FIRST = ("test_eval_benchmark_quick.py", "test_body_build.py")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: the rest keep their order
    if find_shared_data() is not None or os.environ.get("CI"):
        return
    for item in items:
        if item.get_closest_marker("shared_data") is not None:
            item.add_marker(pytest.mark.skip(reason=_missing_reason()))


def pytest_runtest_setup(item: pytest.Item) -> None:
    # under $CI a missing data folder is an error, never a skip
    if item.get_closest_marker("shared_data") is not None and find_shared_data() is None:
        pytest.fail(f"CI is set but {_missing_reason()}", pytrace=False)


def pytest_report_header(config: pytest.Config) -> str:
    root = find_shared_data()
    return f"h4d shared data: {root}" if root else f"h4d shared data: NOT FOUND - {_missing_reason()}"


def pytest_terminal_summary(terminalreporter, exitstatus: int, config: pytest.Config) -> None:
    """Say loudly, in the last lines, when the real-data tests did not run."""
    skipped = [r for r in terminalreporter.stats.get("skipped", []) if "shared data not found" in str(r.longrepr)]
    if skipped:
        terminalreporter.write_sep(
            "!", f"{len(skipped)} tests that need the real data were SKIPPED, not passed", red=True, bold=True
        )
        terminalreporter.write_line(_missing_reason(), yellow=True)


@pytest.fixture(scope="session")
def shared_data_root() -> Path:
    """The real data folder; skips (or fails under $CI) when it is absent."""
    root = find_shared_data()
    if root is None:
        if os.environ.get("CI"):
            pytest.fail(f"CI is set but {_missing_reason()}", pytrace=False)
        pytest.skip(_missing_reason())
    return root


# ------------------------------------------------------------------ toy stand-ins
# A tiny SMPL-format body (one cube per joint, rigidly skinned) and toy clips/identities,
# so data tests run in seconds without the shipped body or the real data.
_TOY_JOINTS = [
    (0, 0.9, 0),
    (0.1, 0.85, 0),
    (-0.1, 0.85, 0),
    (0, 1.0, 0),
    (0.1, 0.5, 0),
    (-0.1, 0.5, 0),
    (0, 1.1, 0),
    (0.1, 0.1, 0),
    (-0.1, 0.1, 0),
    (0, 1.2, 0),
    (0.1, 0.03, 0.1),
    (-0.1, 0.03, 0.1),
    (0, 1.45, 0),
    (0.07, 1.38, 0),
    (-0.07, 1.38, 0),
    (0, 1.6, 0),
    (0.18, 1.4, 0),
    (-0.18, 1.4, 0),
    (0.45, 1.4, 0),
    (-0.45, 1.4, 0),
    (0.7, 1.4, 0),
    (-0.7, 1.4, 0),
    (0.78, 1.4, 0),
    (-0.78, 1.4, 0),
]


def make_toy_body_arrays(half: float = 0.04):
    import numpy as np

    from h4d.body.joints import SMPL_PARENTS

    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) * half
    cube_faces = np.array(
        [
            [0, 1, 3],
            [0, 3, 2],
            [4, 6, 7],
            [4, 7, 5],
            [0, 4, 5],
            [0, 5, 1],
            [2, 3, 7],
            [2, 7, 6],
            [0, 2, 6],
            [0, 6, 4],
            [1, 5, 7],
            [1, 7, 3],
        ]
    )
    joints = np.array(_TOY_JOINTS, float)
    verts = (joints[:, None] + corners[None]).reshape(-1, 3)
    faces = np.concatenate([cube_faces + 8 * j for j in range(24)])
    part = np.repeat(np.arange(24), 8)
    weights = np.eye(24)[part]
    regressor = weights.T / 8.0
    rng = np.random.default_rng(0)
    return {
        "v_template": verts,
        "f": faces,
        "weights": weights,
        "J_regressor": regressor,
        "shapedirs": rng.normal(0, 0.002, (len(verts), 3, 10)),
        "posedirs": np.zeros((len(verts), 3, 207)),
        "parents": np.array(SMPL_PARENTS),
        "part_ids": part,
        "keypoint_vertex_ids": np.arange(21) * 9,
    }


def toy_pose_offsets(identity, offsets, pose):
    """Stand-in pose-dependent clothing term: scales the offsets with the pose's magnitude."""
    import torch

    return offsets[None] * (1 + 0.2 * torch.tanh(pose[:, 3:].norm(dim=1)))[:, None, None]


@pytest.fixture(scope="session")
def toy_body():
    from h4d.body.model import BodyModel

    return BodyModel(make_toy_body_arrays(), name="toy")


def make_toy_inputs(
    body, lengths=(80, 100, 60, 90, 70, 110), splits=("train", "train", "train", "test", "test", "novel")
):
    import numpy as np

    from h4d.data.build import BuildInputs
    from h4d.data.store import Clips, Identities

    rng = np.random.default_rng(7)
    poses, trans = [], []
    for T in lengths:
        t = np.arange(T)[:, None] / 30.0
        freq, phase = rng.uniform(0.5, 2, (1, 72)), rng.uniform(0, 6, (1, 72))
        poses.append(0.4 * np.sin(2 * np.pi * freq * t + phase))
        trans.append(np.concatenate([t * 1.2 + 5.0, 0.9 + 0 * t, 0 * t - 3.0], 1))  # far from the origin
    n_ids = 5
    ids = Identities(
        names=np.array([f"toy{i:02d}" for i in range(n_ids)]),
        splits=np.array(["train"] * 3 + ["test"] * 2),
        outfits=np.array(['{"suit": "toy"}'] * n_ids),
        betas=rng.normal(0, 1, (n_ids, 10)).astype(np.float32),
        offsets=rng.normal(0, 0.005, (n_ids, body.num_vertices, 3)).astype(np.float32),
    )
    clips = Clips(
        names=np.array([f"c{i}" for i in range(len(lengths))]),
        subjects=np.array(["s"] * len(lengths)),
        splits=np.array(splits),
        sources=np.array(["synthetic"] * len(lengths)),
        frame_offsets=np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64),
        poses=np.concatenate(poses).astype(np.float32),
        trans=np.concatenate(trans).astype(np.float32),
        fps=30.0,
    )
    return BuildInputs(
        clips=clips,
        identities=ids,
        body=body,
        body_name="toy",
        pose_offsets_fn=toy_pose_offsets,
        pose_offsets_name="conftest:toy_pose_offsets",
        source={"kind": "synthetic test data"},
    )


@pytest.fixture(scope="session")
def toy_dataset(tmp_path_factory, toy_body):
    """A built toy dataset folder (tiny counts) and its inputs."""
    from h4d.data.build import BuildConfig, build_dataset

    root = tmp_path_factory.mktemp("open4d")
    inputs = make_toy_inputs(toy_body)
    config = BuildConfig(n_points=256, n_val=5, eval_counts={"test": 6, "test_id": 4, "novel": None})
    build_dataset(inputs, root, config)
    return root, inputs, config


@pytest.fixture(scope="module")
def toy_model(toy_dataset, toy_body):
    """An untrained narrow H4D on the toy body, with the LMM fitted on the toy training windows."""
    import torch

    from h4d.data.store import training_pose_windows
    from h4d.model.config import H4DConfig
    from h4d.model.h4d import H4D
    from h4d.model.lmm import LinearMotionModel

    root, _, _ = toy_dataset
    poses, fps, fingerprint = training_pose_windows(root)
    torch.manual_seed(0)
    return H4D(H4DConfig.narrow(), toy_body, LinearMotionModel.fit(poses, fps, fingerprint)).eval()
