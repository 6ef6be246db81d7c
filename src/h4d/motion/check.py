"""Verification of imported CMU motion: bone directions, feet, NaN, flips, frame rates.

Every trial of data/cmu/MANIFEST.tsv is imported with the importer's own settings; the
numbers go to docs/motion.md (`h4d motion check --report docs/motion.md`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from h4d.body.joints import SMPL_JOINT_NAMES, SMPL_PARENTS
from h4d.errors import H4DError
from h4d.motion.clips import cmu_trials, default_rest_joints, import_motion
from h4d.motion.fk import smpl_forward_kinematics
from h4d.motion.resample import resample
from h4d.motion.retarget import FOOT_JOINTS, default_foot_heights, lowest_sole
from h4d.motion.rotations import angle_between, rotation_angle

CONTACT_M = 0.03  # a foot is in contact when its sole is within 3 cm of the clip's ground
FLOAT_M = 0.10  # both feet this far above the ground: airborne or floating
SINK_M = -0.03
JUMP_DEG = 90.0
HYPEREXTEND_DEG = 15.0
BODY_JOINTS = list(range(1, 22))


@dataclass
class TrialCheck:
    trial: str
    subject: str
    split: str
    format: str
    joint_map: str = ""
    frames_in: int = 0
    fps_in: float = 0.0
    frames_out: int = 0
    bone_error: dict[str, tuple[float, float, int]] = field(default_factory=dict)  # label -> (mean, max, frames)
    nan: bool = False
    sole_p5_p50_p95: tuple[float, float, float] = (np.nan, np.nan, np.nan)
    airborne_frac: float = np.nan
    sunk_frac: float = np.nan
    ground_shift: float = np.nan
    slide_target: float = np.nan
    slide_source: float = np.nan
    knee_back_frac: float = np.nan
    elbow_back_frac: float = np.nan
    jumps: int = 0
    root_speed: float = np.nan
    angular_speed_p95: float = np.nan
    cadence: float = np.nan
    flight_accel: list[float] = field(default_factory=list)
    fps_note: str = ""
    problems: list[str] = field(default_factory=list)
    error: str | None = None


def check_trial(entry, data_root, rest_joints: np.ndarray, fps_out: float = 30.0, source_fps: float | None = None) -> TrialCheck:
    out = TrialCheck(entry.trial, entry.subject, entry.split, entry.format)
    try:
        motion, result, _, _ = import_motion(entry.trial, data_root, rest_joints, source_fps=source_fps)
    except H4DError as exc:
        out.error = str(exc)
        out.problems.append(f"import failed: {exc}")
        return out
    out.joint_map, out.frames_in, out.fps_in = result.joint_map, motion.num_frames, motion.fps
    out.ground_shift = result.ground_shift
    _, joints = smpl_forward_kinematics(result.rotations, rest_joints, SMPL_PARENTS, result.trans)
    for pair in result.pairs:
        err = angle_between(joints[:, pair.smpl_to] - joints[:, pair.smpl_from], pair.source_dirs)
        out.bone_error[pair.label] = (float(err.mean()), float(err.max()), len(err))

    rot, trans = resample(result.rotations, result.trans, result.fps, fps_out)
    out.frames_out = rot.shape[0]
    out.nan = not (np.all(np.isfinite(rot)) and np.all(np.isfinite(trans)) and np.all(np.isfinite(result.poses)))
    _, j30 = smpl_forward_kinematics(rot, rest_joints, SMPL_PARENTS, trans)
    sole = lowest_sole(j30, default_foot_heights(rest_joints))
    out.sole_p5_p50_p95 = tuple(float(v) for v in np.percentile(sole, [5, 50, 95]))
    out.airborne_frac = float(np.mean(sole > FLOAT_M))
    out.sunk_frac = float(np.mean(sole < SINK_M))
    out.slide_target = _sliding(j30[:, FOOT_JOINTS], fps_out, default_foot_heights(rest_joints))
    src_feet = result.source_feet
    if np.all(np.isfinite(src_feet)):
        pos = resample_positions(src_feet, result.fps, fps_out)
        out.slide_source = _sliding(pos, fps_out, np.zeros(4))
    # Knees bend about +X (shin swings back); elbows about -Y (left) / +Y (right).
    knee = _rotvec(rot[:, [4, 5]])
    out.knee_back_frac = float(np.mean(knee[..., 0] < -np.radians(HYPEREXTEND_DEG)))
    elbow = _rotvec(rot[:, [18, 19]])
    out.elbow_back_frac = float(np.mean(np.concatenate([elbow[:, 0, 1] > np.radians(HYPEREXTEND_DEG),
                                                         elbow[:, 1, 1] < -np.radians(HYPEREXTEND_DEG)])))
    step = rotation_angle(np.swapaxes(rot[:-1], -1, -2) @ rot[1:])  # (T-1, 24)
    out.jumps = int(np.sum(step > JUMP_DEG))
    # Speeds at the frame rate used, for the frame-rate decisions.
    out.root_speed = float(np.median(np.linalg.norm(np.diff(trans[:, [0, 2]], axis=0), axis=-1)) * fps_out)
    out.angular_speed_p95 = float(np.percentile(step[:, BODY_JOINTS], 95) * fps_out)
    out.cadence = cadence(j30, fps_out)
    out.flight_accel = flight_accelerations(joints, lowest_sole(joints, default_foot_heights(rest_joints)), result.fps)
    out.fps_note = next((n for n in motion.notes if "fps" in n and ("framerates" in n or "declared" in n)), "")
    _judge(out)
    return out


def resample_positions(values: np.ndarray, fps_in: float, fps_out: float) -> np.ndarray:
    from h4d.motion.resample import resample_linear, sample_times

    return resample_linear(values, sample_times(values.shape[0], fps_in, fps_out))


def _rotvec(mats: np.ndarray) -> np.ndarray:
    from h4d.motion.rotations import matrix_to_axis_angle

    return matrix_to_axis_angle(mats)


def _sliding(feet: np.ndarray, fps: float, heights: np.ndarray) -> float:
    """Mean horizontal speed (m/s) of the lowest foot joint over frames where it stays the
    lowest and within CONTACT_M of the clip's ground (5th percentile)."""
    sole = feet[..., 1] - heights  # (T, 4)
    lowest = np.argmin(sole, axis=1)
    ground = np.percentile(sole.min(axis=1), 5)
    contact = sole[np.arange(len(sole)), lowest] < ground + CONTACT_M
    same = (lowest[1:] == lowest[:-1]) & contact[1:] & contact[:-1]
    if not np.any(same):
        return float("nan")
    idx = np.nonzero(same)[0]
    step = feet[idx + 1, lowest[idx]][:, [0, 2]] - feet[idx, lowest[idx]][:, [0, 2]]
    return float(np.mean(np.linalg.norm(step, axis=-1)) * fps)


def cadence(joints: np.ndarray, fps: float) -> float:
    """Steps per second: sign changes (with 5 cm hysteresis) of the left-minus-right ankle
    offset along the body's forward direction, per second of clip."""
    lateral = joints[:, 1] - joints[:, 2]
    forward = np.cross(lateral, [0.0, 1.0, 0.0])
    forward[:, 1] = 0
    forward /= np.maximum(np.linalg.norm(forward, axis=-1, keepdims=True), 1e-9)
    signal = np.sum((joints[:, 7] - joints[:, 8]) * forward, axis=-1)
    state, steps = 0, 0
    for v in signal:
        if v > 0.05 and state <= 0:
            steps, state = steps + (state < 0), 1
        elif v < -0.05 and state >= 0:
            steps, state = steps + (state > 0), -1
    return steps * fps / len(signal)


def flight_accelerations(joints: np.ndarray, sole: np.ndarray, fps: float, min_s: float = 0.2) -> list[float]:
    """Vertical acceleration (m/s^2) of the mean joint position (a stand-in for the centre
    of mass) in each flight phase of at least `min_s` seconds (both soles > 8 cm), from a
    parabola fit to the middle 80 %. Ballistic flight gives -9.8 at the right frame rate."""
    air = sole > 0.08
    out, i, n = [], 0, len(air)
    while i < n:
        if not air[i]:
            i += 1
            continue
        j = i
        while j < n and air[j]:
            j += 1
        if (j - i) / fps >= min_s:
            a, b = i + (j - i) // 10, j - (j - i) // 10
            t = np.arange(a, b) / fps
            y = joints[a:b].mean(axis=1)[:, 1]
            coef = np.polyfit(t, y, 2)
            # Uneven terrain (standing on a box) is not flight: keep clear parabolas only.
            if coef[0] < -1.0:
                out.append(float(2 * coef[0]))
        i = j
    return out


def _judge(c: TrialCheck) -> None:
    if c.nan:
        c.problems.append("NaN in poses or translation")
    bones = {k: v for k, v in c.bone_error.items() if "->" in k}
    worst = max(bones.items(), key=lambda kv: kv[1][0], default=None)
    if worst and worst[1][0] > 1.0:
        c.problems.append(f"bone {worst[0]} off by {worst[1][0]:.1f} deg on average")
    if c.jumps:
        c.problems.append(f"{c.jumps} joint rotations jump > {JUMP_DEG:g} deg between frames")
    if c.knee_back_frac > 0.01:
        c.problems.append(f"knee bends backwards > {HYPEREXTEND_DEG:g} deg in {100 * c.knee_back_frac:.1f}% of frames")
    if c.elbow_back_frac > 0.01:
        c.problems.append(f"elbow bends backwards > {HYPEREXTEND_DEG:g} deg in {100 * c.elbow_back_frac:.1f}% of frames")
    if c.sunk_frac > 0.05:
        c.problems.append(f"feet below ground (< {100 * SINK_M:.0f} cm) in {100 * c.sunk_frac:.0f}% of frames")
    if np.isfinite(c.slide_source) and c.slide_target > c.slide_source + 0.05:
        c.problems.append(f"retarget adds foot sliding ({c.slide_target:.2f} vs source {c.slide_source:.2f} m/s)")


def check_all(data_root=None, fps_out: float = 30.0, trials: list[str] | None = None,
              rest_joints: np.ndarray | None = None) -> list[TrialCheck]:
    rest = default_rest_joints() if rest_joints is None else rest_joints
    entries = [e for e in cmu_trials(data_root) if trials is None or e.trial in trials]
    return [check_trial(e, data_root, rest, fps_out) for e in tqdm(entries, desc="check motion", unit="trial")]


def bone_error_table(results: list[TrialCheck]) -> dict[str, tuple[float, float, int]]:
    """Per SMPL bone label: frame-weighted mean and max angle over all trials."""
    acc: dict[str, list[float]] = {}
    for r in results:
        for label, (mean, mx, n) in r.bone_error.items():
            a = acc.setdefault(label, [0.0, 0.0, 0])
            a[0] += mean * n
            a[1] = max(a[1], mx)
            a[2] += n
    order = {name: i for i, name in enumerate(SMPL_JOINT_NAMES)}
    keys = sorted(acc, key=lambda k: (order.get(k.split("->")[0].split(" ")[0], 99), k))
    return {k: (acc[k][0] / acc[k][2], acc[k][1], int(acc[k][2])) for k in keys}
