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


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if find_shared_data() is not None or os.environ.get("CI"):
        return
    for item in items:
        if item.get_closest_marker("shared_data") is not None:
            item.add_marker(pytest.mark.skip(reason=_missing_reason()))


def pytest_runtest_setup(item: pytest.Item) -> None:
    # under $CI a missing data folder is an error, never a skip
    if item.get_closest_marker("shared_data") is not None and find_shared_data() is None:
        pytest.fail(f"CI is set but {_missing_reason()}", pytrace=False)


@pytest.fixture(scope="session")
def shared_data_root() -> Path:
    """The real data folder; skips (or fails under $CI) when it is absent."""
    root = find_shared_data()
    if root is None:
        if os.environ.get("CI"):
            pytest.fail(f"CI is set but {_missing_reason()}", pytrace=False)
        pytest.skip(_missing_reason())
    return root
