"""Where things are: packaged assets, the shared raw data, the shipped model.

One rule for the raw data folder (CMU motion, MakeHuman assets; never copied into the
repository), used by every reader:
1. an explicit path (argument, `--data`) is the only candidate: it wins, and a wrong one is
   an error for the caller to report, never a silent fall-back to another copy;
2. else `$H4D_SHARED_DATA` when set (again the only candidate);
3. else `../shared/data` relative to the current directory, then to this source checkout.

Packaged assets (shipped bodies, configs, the embedded motion) resolve through
`importlib.resources`, so they are found in a wheel install as in a checkout.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

SHARED_DATA_ENV = "H4D_SHARED_DATA"
DEFAULT_SHARED_DATA = Path("..") / "shared" / "data"


def packaged(*parts: str) -> Path:
    """A file or folder shipped inside the h4d package (e.g. packaged("body", "assets"))."""
    return Path(str(resources.files("h4d").joinpath(*parts)))


def source_checkout() -> Path | None:
    """The repository root when h4d runs from a `src/` checkout (editable install), else None."""
    here = Path(__file__).resolve()
    return here.parents[2] if here.parent.parent.name == "src" else None


def shared_data_candidates(path: str | Path | None = None) -> list[Path]:
    """The folders to try, in order (see the module docstring)."""
    if path is not None:
        return [Path(path).expanduser()]
    env = os.environ.get(SHARED_DATA_ENV)
    if env:
        return [Path(env).expanduser()]
    candidates = [Path.cwd() / DEFAULT_SHARED_DATA]
    checkout = source_checkout()
    if checkout is not None:
        candidates.append(checkout / DEFAULT_SHARED_DATA)
    return candidates


def find_shared_data(path: str | Path | None = None, require: str | None = None) -> Path | None:
    """The first candidate folder that exists (and holds `require`, e.g. "makehuman"), or None."""
    for candidate in shared_data_candidates(path):
        if candidate.is_dir() and (require is None or (candidate / require).is_dir()):
            return candidate.resolve()
    return None


SHIPPED_MODEL = ("model", "assets", "h4d-cpu.pt")


def shipped_checkpoint() -> Path | None:
    """The shipped model, package data h4d/model/assets/h4d-cpu.pt (in a wheel as in a
    checkout); None when the install lacks it."""
    path = packaged(*SHIPPED_MODEL)
    return path if path.is_file() else None
