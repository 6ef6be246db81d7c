"""Repair of short rotation glitches in source motion (before retargeting).

Measured on data/cmu (docs/motion.md): every joint rotation that jumps > 90 deg between
30-fps output frames is already in the source's own local rotations; the retarget copies
them. Most are spikes: a joint (CMU's ASF hands above all) flips by 150-180 deg for one to
a few source frames and comes back. Those are repaired here: a frame is suspect when it
is further from the last good frame than a joint can turn in that time (MAX_DEG_PER_S plus
a small tolerance); if a later frame within MAX_GAP_S is reachable again, the suspect
frames in between are replaced by slerp between the two good frames (a frame counts as
back when it is nearer the last good frame than the first suspect one). A jump that does not
come back within MAX_GAP_S is a sustained change (a knee or foot that swings over to a
different solution and stays): it is not guessed at, but reported so the trial can be
listed.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from h4d.body.rotations import matrix_to_quaternion, quaternion_to_matrix, rotation_angle, slerp
from h4d.motion.source import SourceMotion

# 90 deg per 1/30 s: the output-frame jump the check flags. Real CMU motion peaks near
# 3000 deg/s for single 120-fps steps (01_01 jumps, 61_01 salsa spins), glitches reach
# 6000-18000 deg/s.
MAX_DEG_PER_S = 2700.0
TOLERANCE_DEG = 10.0
MAX_GAP_S = 0.25


@dataclass
class Glitch:
    joint: str
    start: int  # first suspect source frame
    stop: int  # first frame after the run (exclusive)
    jump_deg: float  # rotation from the last good frame to the first suspect one
    repaired: bool

    def describe(self, fps: float) -> str:
        what = "repaired (slerp across)" if self.repaired else "not repaired (does not come back)"
        return (
            f"{self.joint}: {self.jump_deg:.0f} deg turn at {self.start / fps:.2f} s over "
            f"{self.stop - self.start} frame(s), {what}"
        )


def find_glitches(
    rotations: np.ndarray,
    fps: float,
    max_deg_per_s: float = MAX_DEG_PER_S,
    tolerance_deg: float = TOLERANCE_DEG,
    max_gap_s: float = MAX_GAP_S,
) -> list[tuple[int, int, float, bool]]:
    """Suspect runs in one joint's local rotations (T, 3, 3): (start, stop, jump, repairable).

    A repairable run [start, stop) has good frames start-1 and stop on either side, close
    enough for the allowed speed over the gap."""
    t = rotations.shape[0]
    per_frame = max_deg_per_s / fps
    max_gap = max(1, int(round(max_gap_s * fps)))
    runs: list[tuple[int, int, float, bool]] = []
    # Fast path: while the last good frame is the previous one, only steps over the limit matter.
    step_ok = rotation_angle(np.swapaxes(rotations[:-1], -1, -2) @ rotations[1:]) <= per_frame + tolerance_deg
    bad_steps = np.nonzero(~step_ok)[0]
    good, k = 0, 1
    while k < t:
        if good == k - 1:
            nxt = bad_steps[np.searchsorted(bad_steps, good)] if np.any(bad_steps >= good) else t - 1
            good, k = int(nxt), int(nxt) + 1
            if k >= t:
                break
        if rotation_angle(rotations[good].T @ rotations[k]) <= per_frame * (k - good) + tolerance_deg:
            good, k = k, k + 1
            continue
        start = k
        jump = float(rotation_angle(rotations[good].T @ rotations[k]))
        stop = None
        for m in range(k + 1, min(t, good + max_gap + 1)):
            back = rotation_angle(rotations[good].T @ rotations[m])
            # Came back: reachable from the good frame, and nearer to it than to the glitch
            # (a joint that stays in its new configuration is a sustained change).
            if back <= per_frame * (m - good) + tolerance_deg and back < rotation_angle(
                rotations[start].T @ rotations[m]
            ):
                stop = m
                break
        if stop is None:
            # Sustained: accept the new rotation as the motion from here on (consecutive
            # over-fast steps of one turn are one run).
            if runs and not runs[-1][3] and runs[-1][1] == start:
                first = runs[-1][0]
                runs[-1] = (first, start + 1, float(rotation_angle(rotations[first - 1].T @ rotations[start])), False)
            else:
                runs.append((start, start + 1, jump, False))
            good, k = start, start + 1
        else:
            runs.append((start, stop, jump, True))
            good, k = stop, stop + 1
    return runs


def driving_joints(motion: SourceMotion, names: list[str]) -> list[int]:
    """Source joints whose rotation moves any of `names`: the named joints and their ancestors."""
    keep: set[int] = set()
    for name in names:
        k = motion.index(name)
        while k >= 0 and k not in keep:
            keep.add(k)
            k = int(motion.parents[k])
    return sorted(keep)


def repair_glitches(
    motion: SourceMotion, joints: list[int] | None = None, **limits: float
) -> tuple[SourceMotion, list[Glitch]]:
    """A copy of `motion` with short spikes in the local rotations of `joints` (default
    all) slerped across, and the list of every suspect run found."""
    if motion.num_frames < 3:
        return motion, []
    rotations = motion.rotations.copy()
    found: list[Glitch] = []
    for j in range(len(motion.joint_names)) if joints is None else joints:
        runs = find_glitches(rotations[:, j], motion.fps, **limits)
        if not runs:
            continue
        quats = matrix_to_quaternion(rotations[:, j])
        for start, stop, jump, ok in runs:
            found.append(Glitch(motion.joint_names[j], start, stop, jump, ok))
            if ok:
                frac = (np.arange(start, stop) - (start - 1)) / (stop - (start - 1))
                q0 = np.broadcast_to(quats[start - 1], (len(frac), 4))
                q1 = np.broadcast_to(quats[stop], (len(frac), 4))
                rotations[start:stop, j] = quaternion_to_matrix(slerp(q0, q1, frac))
    if not found:
        return motion, []
    repaired = sum(g.stop - g.start for g in found if g.repaired)
    notes = [
        *motion.notes,
        f"glitches: {repaired} joint-frames slerped across, {sum(not g.repaired for g in found)} sustained jumps left",
    ]
    return replace(motion, rotations=rotations, notes=notes, unrepaired=motion.rotations, glitches=found), found
