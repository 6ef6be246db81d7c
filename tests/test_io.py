"""Atomic writes (h4d.io): an output that cannot be written is a clear error, and an existing
file is never replaced by a partial one."""

import pytest

from h4d.errors import InputError
from h4d.io import atomic_path, write_bytes_atomic


def _leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


def test_a_folder_as_the_output_is_a_clear_error_and_writes_nothing(tmp_path):
    target = tmp_path / "out"
    target.mkdir()
    (target / "keep.txt").write_text("kept")
    with pytest.raises(InputError, match="is a folder") as err:
        write_bytes_atomic(target, b"data")
    assert str(target) in str(err.value)
    assert sorted(p.name for p in target.iterdir()) == ["keep.txt"] and _leftovers(tmp_path) == []


def test_an_output_under_a_file_is_a_clear_error(tmp_path):
    blocker = tmp_path / "clip.npz"
    blocker.write_bytes(b"a file")
    with pytest.raises(InputError, match="it is a file, not a folder"):
        write_bytes_atomic(blocker / "poses.npz", b"data")
    assert blocker.read_bytes() == b"a file"


def test_an_unwritable_folder_is_a_clear_error(tmp_path, monkeypatch):
    import tempfile

    def denied(*args, **kwargs):  # what a read-only folder gives (root would be let through)
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(tempfile, "mkstemp", denied)
    with pytest.raises(InputError, match="permission denied") as err:
        write_bytes_atomic(tmp_path / "x.bin", b"data")
    assert "x.bin" in str(err.value) and not (tmp_path / "x.bin").exists()


def test_a_failed_write_keeps_the_old_file(tmp_path):
    target = tmp_path / "result.json"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("interrupted")
    assert target.read_text() == "old" and _leftovers(tmp_path) == []
    write_bytes_atomic(target, b"new")
    assert target.read_bytes() == b"new" and _leftovers(tmp_path) == []


def test_a_command_told_to_write_into_a_folder_says_so_before_working(tmp_path, capsys):
    from h4d.cli.main import main

    folder = tmp_path / "out"
    folder.mkdir()
    # the import's work (reading and retargeting a clip) is not done: the output is checked first
    assert main(["motion", "import", str(tmp_path / "missing.bvh"), "-o", str(folder)]) == 2
    assert "is a folder" in capsys.readouterr().err
    assert list(folder.iterdir()) == []
