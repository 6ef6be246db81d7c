"""Can a frame's points be a person at all? Checked before a body is reconstructed from them.

A person in metres spans roughly 0.2 m (a part seen up close) to 3 m (arms raised, with a
little clutter), and is many distinct points. Frames of one or two points, thousands of
copies of one point, a cloud 2 mm or 25 m across, or byte-swapped floats (~1e-40) are not,
and reconstructing them gives a confident wrong body. A frame inside a sequence that fails
becomes a missing frame (the model fills it, as in temporal completion) with a warning; a
sequence where no frame passes is an error that says why, with the scale factor when the
units look like millimetres, centimetres or inches.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from h4d.errors import InputError

MIN_DISTINCT_POINTS = 64
MIN_EXTENT_M, MAX_EXTENT_M = 0.2, 3.0
UNITS = ((0.001, "millimetres"), (0.01, "centimetres"), (0.0254, "inches"))


def person_problem(points: np.ndarray) -> str | None:
    """Why (N, 3) finite points cannot be a person in metres, or None when they can."""
    problem = _problem(np.asarray(points, np.float64))
    if problem and np.asarray(points).dtype == np.float32:
        with np.errstate(all="ignore"):
            swapped = np.asarray(points).byteswap().view(np.float32)
        if _problem(swapped.astype(np.float64)) is None:
            return (
                f"{problem}; with the bytes of each float swapped it is a person: floats read with the wrong byte order"
            )
    return problem


def _problem(points: np.ndarray) -> str | None:
    if not np.isfinite(points).all():
        return "the points hold NaN or infinite values"
    distinct = len(np.unique(points, axis=0)) if len(points) else 0
    if distinct < MIN_DISTINCT_POINTS:
        return f"{distinct} distinct point(s): too few to be a person (at least {MIN_DISTINCT_POINTS})"
    magnitude = float(np.abs(points).max())
    if 0.0 < magnitude < 1e-20:
        return (
            f"coordinates of ~{magnitude:.0e}: not metres; floats read with the wrong byte order "
            "(big- vs little-endian)?"
        )
    low, high = np.percentile(points, [1, 99], axis=0)  # robust to a few stray points
    extent = float((high - low).max())
    if extent < MIN_EXTENT_M:
        return f"{extent * 1000:.3g} mm across: too small to be a person in metres"
    if extent > MAX_EXTENT_M:
        fits = [
            (abs(np.log(extent * factor / 1.7)), factor, unit)
            for factor, unit in UNITS
            if 0.4 <= extent * factor <= 2.5
        ]
        if fits:  # the unit that makes the most typical person (1.7 m)
            _, factor, unit = min(fits)
            return (
                f"{extent:.3g} m across: too large for a person in metres; it looks like {unit} "
                f"(scale the points by {factor:g})"
            )
        return f"{extent:.3g} m across: too large to be a person in metres"
    return None


def screen_frames(
    frames: Sequence[np.ndarray | None], names: Sequence[str], where: str | Path | None = None, warn=None
) -> list[np.ndarray | None]:
    """Frames that cannot be a person become None (missing), each with a warning naming its
    file; raises InputError when none is left."""
    warn = warn or (lambda message: print(f"h4d: warning: {message}", file=sys.stderr))
    screened, problems = [], []
    for points, name in zip(frames, names):
        problem = None if points is None else person_problem(points)
        if problem:
            problems.append((name, problem))
            screened.append(None)
        else:
            screened.append(points)
    if problems and all(f is None for f in screened):
        name, problem = problems[0]
        more = f" (and the other {len(problems) - 1} frame(s))" if len(problems) > 1 else ""
        raise InputError(f"{name}{more}: {problem}", where)
    for name, problem in problems:
        warn(f"{name}: {problem}; treated as a missing frame")
    return screened
