"""Checks of command-line values shared by several commands.

Every numeric option is declared with a `Ranged` type, so argparse refuses a value outside
its range before any handler runs (exit code 2, the option and the range in the message),
and the tests can read each option's range from the parser itself.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path

MAX_FPS = 1000.0
MAX_INDEX = 2**31 - 1  # window / frame indices and counts without a natural limit
MAX_SEED = 2**32 - 1  # numpy's seed range


@dataclass(frozen=True)
class Ranged:
    """An argparse `type`: an int or float in [low, high], or (low, high] when `low_open`.

    NaN and infinities are never in range. `high=None` means no upper limit (floats only;
    integer options always name their largest value so it can be tested)."""

    kind: type
    low: float
    high: float | None
    low_open: bool = False

    def __post_init__(self) -> None:
        if self.kind not in (int, float):
            raise TypeError("Ranged is for int or float options")
        if self.kind is int and (self.high is None or self.low_open):
            raise TypeError("an integer option names its closed range [low, high]")

    @property
    def __name__(self) -> str:  # argparse names the type in its messages
        return "integer" if self.kind is int else "number"

    def describe(self) -> str:
        def text(value: float) -> str:
            return str(int(value)) if self.kind is int else f"{value:g}"

        left = "(" if self.low_open else "["
        right = "inf)" if self.high is None else f"{text(self.high)}]"
        return f"{left}{text(self.low)}, {right}"

    def contains(self, value: float) -> bool:
        if not math.isfinite(value):
            return False
        above = value > self.low if self.low_open else value >= self.low
        return above and (self.high is None or value <= self.high)

    def __call__(self, text: str):
        try:
            value = self.kind(text)
        except (TypeError, ValueError):
            raise argparse.ArgumentTypeError(
                f"expected {'an integer' if self.kind is int else 'a number'}, got {text!r}"
            ) from None
        if not self.contains(value):
            raise argparse.ArgumentTypeError(f"must be in {self.describe()}, got {text}")
        return value


def count(low: int = 1, high: int = MAX_INDEX) -> Ranged:
    """An integer option in [low, high] (a count, an index, a step number)."""
    return Ranged(int, low, high)


def positive(high: float | None = None) -> Ranged:
    """A float option > 0 (a rate, a duration, a learning rate)."""
    return Ranged(float, 0.0, high, low_open=True)


def between(low: float, high: float) -> Ranged:
    """A float option in [low, high]."""
    return Ranged(float, low, high)


SEED = count(0, MAX_SEED)
FRAME_RATE = positive(MAX_FPS)
THREADS = count(1, 1024)


def output_path(text: str) -> Path:
    """An argparse `type` for output options: an empty name would mean the current folder."""
    if not text.strip():
        raise argparse.ArgumentTypeError("an empty path; name the file or folder to write")
    return Path(text)


def box(text: str) -> tuple[float, float, float, float, float, float]:
    """An argparse `type` for a box in metres: 'xmin,ymin,zmin,xmax,ymax,zmax', finite, max > min."""
    parts = [t.strip() for t in text.split(",")]
    try:
        values = [float(t) for t in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected six numbers xmin,ymin,zmin,xmax,ymax,zmax, got {text!r}") from None
    if len(values) != 6 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected six finite numbers xmin,ymin,zmin,xmax,ymax,zmax, got {text!r}")
    if any(values[k + 3] <= values[k] for k in range(3)):
        raise argparse.ArgumentTypeError(f"each max must exceed its min, got {text!r}")
    return (values[0], values[1], values[2], values[3], values[4], values[5])
