"""Where the shared raw data lives (never copied into the repository)."""

from __future__ import annotations

import os
from pathlib import Path

DEFAULT_DATA = Path("..") / "shared" / "data"
_REPO_ROOT = Path(__file__).resolve().parents[3]


def find_data_root(path: str | Path | None = None) -> Path | None:
    """Resolve the raw data folder: an explicit path (relative to the CWD, else to the
    repository's root), else $H4D_SHARED_DATA, else `../shared/data`. None when absent."""
    if path is None:
        env = os.environ.get("H4D_SHARED_DATA")
        path = Path(env) if env else DEFAULT_DATA
    path = Path(path)
    candidates = [path] if path.is_absolute() else [Path.cwd() / path, _REPO_ROOT / path]
    for candidate in candidates:
        if candidate.is_dir():
            return candidate.resolve()
    return None
