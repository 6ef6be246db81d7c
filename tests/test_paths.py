"""One rule for where the shared data is: an explicit path wins, then $H4D_SHARED_DATA,
then ../shared/data; packaged assets through importlib.resources."""

from __future__ import annotations

import pytest

from h4d.errors import InputError
from h4d.paths import SHARED_DATA_ENV, find_shared_data, packaged, shared_data_candidates


def test_explicit_path_wins_over_the_environment(tmp_path, monkeypatch):
    env, explicit = tmp_path / "env", tmp_path / "explicit"
    env.mkdir()
    monkeypatch.setenv(SHARED_DATA_ENV, str(env))
    assert find_shared_data() == env.resolve()
    assert find_shared_data(explicit) is None  # no fall-back to $H4D_SHARED_DATA
    explicit.mkdir()
    assert find_shared_data(explicit) == explicit.resolve()
    assert shared_data_candidates(explicit) == [explicit]


def test_require_a_subfolder(tmp_path, monkeypatch):
    monkeypatch.setenv(SHARED_DATA_ENV, str(tmp_path))
    assert find_shared_data(require="makehuman") is None
    (tmp_path / "makehuman").mkdir()
    assert find_shared_data(require="makehuman") == tmp_path.resolve()


def test_default_is_shared_data_beside_the_cwd(tmp_path, monkeypatch):
    monkeypatch.delenv(SHARED_DATA_ENV, raising=False)
    (tmp_path / "shared" / "data").mkdir(parents=True)
    (tmp_path / "work").mkdir()
    monkeypatch.chdir(tmp_path / "work")
    assert find_shared_data() == (tmp_path / "shared" / "data").resolve()


def test_every_reader_uses_the_rule(tmp_path, monkeypatch):
    from h4d.clothing.assets import resolve_data_root as clothing_root
    from h4d.motion.clips import resolve_data_root as motion_root

    monkeypatch.setenv(SHARED_DATA_ENV, str(tmp_path))
    (tmp_path / "makehuman").mkdir()
    assert motion_root() == clothing_root() == tmp_path.resolve()
    with pytest.raises(InputError, match="data folder not found"):
        motion_root(tmp_path / "nowhere")
    assert clothing_root(tmp_path / "nowhere") is None and clothing_root(None) is None


def test_packaged_assets_are_found():
    assert (packaged("body", "assets") / "open-smpl.npz").is_file()
    assert (packaged("configs") / "cpu.yaml").is_file()
