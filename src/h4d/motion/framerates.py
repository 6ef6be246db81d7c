"""The frame rate each CMU trial in data/cmu is imported at, and why.

Decided with `h4d motion check` (docs/motion.md, "Frame rates"), by two rate-dependent
measures compared with trusted 120 fps CMU captures: the vertical acceleration of the
body during flight phases (ballistic, so it must be -9.8 m/s^2; it scales with fps^2) and
the step cadence (steps/s scale with fps). Trials not listed keep their file's declared
rate (AMC files declare none: 120 fps, CMU's capture rate).
"""

from __future__ import annotations

_SALSA = (
    "cadence 1.8-2.5 steps/s at 120 fps, i.e. salsa tempo; 60 fps would give 0.9-1.2 steps/s; "
    "no flight phases to test gravity; declared 120 kept"
)

# trial -> (fps to use, evidence)
FPS_DECISIONS: dict[str, tuple[float, str]] = {
    "87_03": (
        60.0,
        "flight-phase acceleration -45.7 m/s^2 at 120 fps, -11.4 at 60 fps; "
        "trusted 120 fps jumps (01_01, 02_04) give -8.5 to -9.4",
    ),
    "05_01": (
        120.0,
        "declared 25 fps gives 0.29 steps/s and 0.18 m/s for a walk; "
        "120 fps gives 1.41 steps/s, 0.88 m/s like trusted walks (1.4-2.0 steps/s)",
    ),
    "49_04": (
        120.0,
        "declared 25 fps gives flight acceleration -0.5 m/s^2 and 0.5 steps/s for a run; "
        "120 fps gives -11.5 m/s^2 and 2.4 steps/s",
    ),
    **{f"{s}_{t:02d}": (120.0, _SALSA) for s in ("60", "61") for t in (1, 2, 3, 4, 5, 6, 7, 9, 10, 11, 12, 13, 14, 15)},
}


def decided_fps(trial: str | None, declared: float) -> tuple[float, str]:
    """The frame rate to use for `trial` and a note saying where it came from."""
    if trial is not None and trial in FPS_DECISIONS:
        fps, why = FPS_DECISIONS[trial]
        return fps, f"{fps:g} fps from h4d.motion.framerates ({why})"
    return declared, f"{declared:g} fps as declared"
