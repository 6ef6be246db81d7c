"""Checks of command-line values shared by several commands (an H4DError: exit code 2)."""

from __future__ import annotations

import math

from h4d.errors import InputError

MAX_FPS = 1000.0


def check_frame_rate(fps: float | None, option: str = "--fps") -> None:
    """A frame rate given on the command line must be finite and in (0, MAX_FPS] (None: not given)."""
    if fps is not None and not (math.isfinite(fps) and 0.0 < fps <= MAX_FPS):
        raise InputError(f"{option} must be in (0, {MAX_FPS:g}], got {fps:g}")
