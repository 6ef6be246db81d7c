"""The frame rate each CMU trial in data/cmu is imported at, and why.

Decided by `h4d motion check` (docs/motion.md, "Frame rates"): per trial, the speed of the
motion at the declared rate is compared with trials whose 120 fps is trusted (original
CMU ASF/AMC captures). Trials not listed use their file's declared rate (AMC: 120 fps).
"""

from __future__ import annotations

# trial -> (fps to use, evidence)
FPS_DECISIONS: dict[str, tuple[float, str]] = {}


def decided_fps(trial: str | None, declared: float) -> tuple[float, str]:
    """The frame rate to use for `trial` and a note saying where it came from."""
    if trial is not None and trial in FPS_DECISIONS:
        fps, why = FPS_DECISIONS[trial]
        return fps, f"{fps:g} fps from h4d.motion.framerates ({why})"
    return declared, f"{declared:g} fps as declared"
