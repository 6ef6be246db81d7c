"""Atomic file writes: an interrupted write never corrupts or replaces an existing output."""

from __future__ import annotations

import contextlib
import io
import os
import tempfile
from pathlib import Path
from typing import Iterator

import numpy as np

from h4d.errors import InputError


def check_output_path(path: str | Path) -> Path:
    """`path` as a Path, or an InputError naming it when no file can be written there: it is a
    folder, or a file stands where one of its folders would be. For commands to call before
    long work; `atomic_path` checks again."""
    path = Path(path)
    try:
        if path.is_dir():
            raise InputError("is a folder: give the name of the file to write", path)
        for parent in path.parents:
            if parent.exists():
                if not parent.is_dir():
                    raise InputError(f"cannot write under {parent}: it is a file, not a folder", path)
                break
    except OSError as exc:  # e.g. a name too long, or a path the system will not even look at
        raise InputError(f"cannot write here ({exc.strerror or exc})", path) from None
    return path


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside `path`; on success it is renamed onto `path`. A `path` that
    is a folder, or under a file, or where nothing may be written, is an InputError naming it
    before anything is written."""
    path = check_output_path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except PermissionError as exc:
        raise InputError(f"cannot write in {path.parent}: permission denied", path) from exc
    except OSError as exc:  # /proc, a read-only file system, a file in the way made meanwhile, ...
        raise InputError(f"cannot write in {path.parent} ({exc.strerror or exc})", path) from None
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.chmod(tmp_path, 0o644)  # mkstemp makes 0600 files
        with open(tmp_path, "rb+") as written:  # on disk before the rename makes it visible
            os.fsync(written.fileno())
        os.replace(tmp_path, path)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def write_bytes_atomic(path: str | Path, data: bytes) -> None:
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())


def write_text_atomic(path: str | Path, text: str) -> None:
    write_bytes_atomic(path, text.encode("utf-8"))


def write_json_atomic(path: str | Path, obj) -> None:
    """`obj` as indented JSON, atomically, creating the parent folder."""
    import json

    Path(path).parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, json.dumps(obj, indent=2) + "\n")


def save_npz_atomic(path: str | Path, compressed: bool = True, **arrays: np.ndarray) -> None:
    buf = io.BytesIO()
    (np.savez_compressed if compressed else np.savez)(buf, **arrays)
    write_bytes_atomic(path, buf.getvalue())


def load_npz(
    path: str | Path, what: str, keys: tuple[str, ...] = (), allow_pickle: bool = False, missing_hint: str = ""
) -> dict[str, np.ndarray]:
    """All arrays of an .npz: the one reader every h4d file goes through. A missing,
    truncated or corrupt file, a required key absent (`keys`) or a pickled object (unless
    `allow_pickle`, for a caller that says it trusts the file) raises InputError naming
    `what` and the file; `missing_hint` is added when the file does not exist."""

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{what} is missing (file not found" + (f"; {missing_hint})" if missing_hint else ")"), path)
    try:
        with np.load(path, allow_pickle=allow_pickle) as data:
            arrays = {k: data[k] for k in data.files}
    except ValueError as exc:
        if "allow_pickle" in str(exc):
            raise InputError(
                f"{what} holds pickled objects, which h4d does not load (save plain arrays)", path
            ) from None
        raise InputError(f"cannot read {what} ({exc})", path) from None
    except Exception as exc:  # zip / zlib / npy decoding errors of truncated or corrupt files
        raise InputError(f"cannot read {what} ({type(exc).__name__}: {exc})", path) from None
    missing = [k for k in keys if k not in arrays]
    if missing:
        raise InputError(f"{what} is missing keys {missing}", path)
    return arrays


def load_npy(path: str | Path, what: str, mmap: bool = False) -> np.ndarray:
    """One plain .npy array (never pickled objects), memory-mapped read-only with `mmap`; a
    missing, truncated or corrupt file raises InputError naming `what` and the file."""
    from h4d.errors import InputError

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{what} is missing (file not found)", path)
    try:
        return np.load(path, allow_pickle=False, mmap_mode="r" if mmap else None)
    except ValueError as exc:
        if "allow_pickle" in str(exc):
            raise InputError(
                f"{what} holds pickled objects, which h4d does not load (save plain arrays)", path
            ) from None
        raise InputError(f"cannot read {what} ({exc})", path) from None
    except Exception as exc:
        raise InputError(f"cannot read {what} ({type(exc).__name__}: {exc})", path) from None


def file_sha256(path: str | Path) -> str:
    """The sha256 of a file's bytes (hex): which file a result was measured on."""
    import hashlib

    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def own_version() -> str:
    """This h4d's version (what files it writes record as `h4d_version`)."""
    from h4d import __version__

    return __version__


def written_by(record: dict) -> str:
    """'written by h4d X' for a checkpoint, cache or manifest that records its writer, else
    that it predates the record (h4d 0.3.0 or earlier): for messages about a format this h4d
    does not read."""
    version = record.get("h4d_version") if isinstance(record, dict) else None
    return f"written by h4d {version}" if version else "written by h4d 0.3.0 or earlier"
