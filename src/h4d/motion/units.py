"""Length units of a skeleton file, detected from the height of its rest pose."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from h4d.errors import InputError

# CMU FAQ: ASF/AMC and the cgspeed BVH conversions are in units of (1/0.45) inches.
CMU_UNIT_M = 0.0254 / 0.45

# (unit name, metres per unit, plausible extent of a standing adult's skeleton in that unit).
# Joint extents run from the ankles / toe tips to the top of the head joint, shorter than
# the body height; the ranges do not overlap.
_UNITS = (
    ("metres", 1.0, (0.9, 2.5)),
    ("CMU units (1/0.45 in)", CMU_UNIT_M, (16.0, 45.0)),
    ("inches", 0.0254, (45.0, 99.0)),
    ("centimetres", 0.01, (99.0, 250.0)),
    ("millimetres", 0.001, (900.0, 2500.0)),
)


def detect_length_scale(rest_positions: np.ndarray, path: str | Path | None = None) -> float:
    """Metres per file unit from rest joint positions (J, 3), Y up, by the vertical extent."""
    extent = float(rest_positions[:, 1].max() - rest_positions[:, 1].min())
    for _, scale, (lo, hi) in _UNITS:
        if lo <= extent < hi:
            return scale
    raise InputError(
        f"cannot tell the length unit: the rest skeleton is {extent:g} units tall; pass length_scale", path
    )
