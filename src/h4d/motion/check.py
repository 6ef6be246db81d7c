"""Verification of imported CMU motion: bone directions, feet, NaN, flips, frame rates.

Every trial of data/cmu/MANIFEST.tsv is imported with the importer's own settings; the
numbers go to docs/motion.md (`h4d motion check --report docs/motion.md`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from tqdm import tqdm

from h4d.body.joints import SMPL_JOINT_NAMES, SMPL_PARENTS
from h4d.errors import H4DError
from h4d.motion.bones import bone_errors, bone_specs
from h4d.motion.clips import cmu_trials, default_rest_joints, import_motion
from h4d.motion.contact import contact_metrics
from h4d.motion.fk import smpl_forward_kinematics
from h4d.motion.limbs import BACKWARDS_DEG as HYPEREXTEND_DEG, limb_problems, limb_report
from h4d.motion.resample import resample
from h4d.motion.reframe import random_frames, reframe
from h4d.motion.retarget import FOOT_JOINTS, default_foot_heights, lowest_sole, retarget
from h4d.body.rotations import rotation_angle
from h4d.motion.skeletons import detect_joint_map

CONTACT_M = 0.03  # a foot is in contact when its sole is within 3 cm of the clip's ground
FLOAT_M = 0.10  # both feet this far above the ground: airborne or floating
SINK_M = -0.03
JUMP_DEG = 90.0
BODY_JOINTS = list(range(1, 22))
# Bounds the check holds trials to (docs/motion.md states them).
SLIDE_EXTRA_MPS = 0.02  # target's planted landmarks may move this much faster than the source's
HEIGHT_P95_M = 0.08  # planted landmarks within this of their flat-foot height (95th percentile)
HIST_BINS = np.linspace(0.0, 180.0, 1801)  # 0.1 deg bins for bone-angle percentiles over all trials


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
    bone_hist: dict[str, np.ndarray] = field(default_factory=dict)  # label -> counts over HIST_BINS
    bone_raw_mean: dict[str, float] = field(default_factory=dict)  # label -> mean against the unrepaired source
    bone_kind: dict[str, str] = field(default_factory=dict)
    aimed: set[str] = field(default_factory=set)  # bone labels the retarget aims at the source bone
    repaired_frames: int = 0  # joint-frames slerped across by the glitch repair
    sustained: list[str] = field(default_factory=list)  # source jumps that do not come back
    jump_list: list[str] = field(default_factory=list)  # "joint at t s (deg)" per remaining output jump
    contact_frac: float = np.nan
    slide_p95: float = np.nan
    height_p95: float = np.nan
    nan: bool = False
    sole_p5_p50_p95: tuple[float, float, float] = (np.nan, np.nan, np.nan)
    airborne_frac: float = np.nan
    sunk_frac: float = np.nan
    ground_shift: float = np.nan
    slide_target: float = np.nan
    slide_source: float = np.nan
    limbs: dict[str, dict[str, float]] = field(default_factory=dict)  # h4d.motion.limbs.limb_report
    reference: str = ""  # rest alignment used: "pose" (the source's T-pose) or "infer"
    # Rig invariance: per SMPL joint (median, p95) degrees between this import and the import of
    # the same motion re-expressed in random local joint frames, with its T-pose ("kept") and
    # with none ("none": the alignment inferred), h4d.motion.reframe.
    invariance: dict[str, np.ndarray] = field(default_factory=dict)
    # ASF/AMC trials: per SMPL joint (median, p95) degrees between the ASF import and the import
    # of the same motion written as BVH (h4d.motion.bvh.write_bvh) and read back by the BVH reader.
    as_bvh: np.ndarray | None = None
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


def check_trial(
    entry, data_root, rest_joints: np.ndarray, fps_out: float = 30.0, source_fps: float | None = None
) -> TrialCheck:
    out = TrialCheck(entry.trial, entry.subject, entry.split, entry.format)
    try:
        motion, result, _, _ = import_motion(entry.trial, data_root, rest_joints, source_fps=source_fps)
    except H4DError as exc:
        out.error = str(exc)
        out.problems.append(f"import failed: {exc}")
        return out
    out.joint_map, out.frames_in, out.fps_in = result.joint_map, motion.num_frames, motion.fps
    out.ground_shift = result.ground_shift
    out.reference = result.reference
    _, joints = smpl_forward_kinematics(result.rotations, rest_joints, SMPL_PARENTS, result.trans)
    if result.source_joints:
        jm = detect_joint_map(motion.joint_names, motion.path)
        kinds = {b.label: b.kind for b in bone_specs(motion, result)}
        raw = bone_errors(motion, result, rest_joints, jm, motion.unrepaired) if motion.unrepaired is not None else None
        for label, err in bone_errors(motion, result, rest_joints, jm).items():
            out.bone_error[label] = (float(err.mean()), float(err.max()), len(err))
            out.bone_hist[label] = np.histogram(err, HIST_BINS)[0]
            out.bone_raw_mean[label] = float((raw[label] if raw is not None else err).mean())
            out.bone_kind[label] = kinds[label]
    out.aimed = {p.label for p in result.pairs}
    if result.source_joints:
        out.invariance = rig_invariance(motion, result, rest_joints, seed=len(out.trial))
    if entry.format == "asf/amc":
        out.as_bvh = asf_against_bvh(motion, result, rest_joints)
    out.repaired_frames = sum(g.stop - g.start for g in motion.glitches if g.repaired)
    out.sustained = [g.describe(motion.fps) for g in motion.glitches if not g.repaired]

    rot, trans = resample(result.rotations, result.trans, result.fps, fps_out)
    out.frames_out = rot.shape[0]
    out.nan = not (np.all(np.isfinite(rot)) and np.all(np.isfinite(trans)) and np.all(np.isfinite(result.poses)))
    _, j30 = smpl_forward_kinematics(rot, rest_joints, SMPL_PARENTS, trans)
    sole = lowest_sole(j30, default_foot_heights(rest_joints))
    out.sole_p5_p50_p95 = tuple(float(v) for v in np.percentile(sole, [5, 50, 95]))
    out.airborne_frac = float(np.mean(sole > FLOAT_M))
    out.sunk_frac = float(np.mean(sole < SINK_M))
    if np.all(np.isfinite(result.source_feet)):
        # At the source rate, same landmarks on both sides, contact from the source.
        c = contact_metrics(joints[:, FOOT_JOINTS], result.source_feet, result.fps, default_foot_heights(rest_joints))
        out.contact_frac, out.slide_target, out.slide_source = c["contact_frac"], c["slide_target"], c["slide_source"]
        out.slide_p95, out.height_p95 = c["slide_target_p95"], c["height_p95"]
    # Knees bend about +X (shin swings back); elbows about -Y (left) / +Y (right): h4d.motion.limbs.
    out.limbs = limb_report(rot, j30)
    out.knee_back_frac = float(np.mean([out.limbs[f"{s}_knee"]["backwards_fraction"] for s in ("left", "right")]))
    out.elbow_back_frac = float(np.mean([out.limbs[f"{s}_elbow"]["backwards_fraction"] for s in ("left", "right")]))
    step = rotation_angle(np.swapaxes(rot[:-1], -1, -2) @ rot[1:])  # (T-1, 24)
    out.jumps = int(np.sum(step > JUMP_DEG))
    out.jump_list = [
        f"{SMPL_JOINT_NAMES[j]} at {f / fps_out:.2f} s ({step[f, j]:.0f} deg)"
        for f, j in zip(*np.nonzero(step > JUMP_DEG))
    ]
    # Speeds at the frame rate used, for the frame-rate decisions.
    out.root_speed = float(np.median(np.linalg.norm(np.diff(trans[:, [0, 2]], axis=0), axis=-1)) * fps_out)
    out.angular_speed_p95 = float(np.percentile(step[:, BODY_JOINTS], 95) * fps_out)
    out.cadence = cadence(j30, fps_out)
    out.flight_accel = flight_accelerations(joints, lowest_sole(joints, default_foot_heights(rest_joints)), result.fps)
    out.fps_note = next((n for n in motion.notes if "fps" in n and ("framerates" in n or "declared" in n)), "")
    _judge(out)
    return out


def rig_invariance(motion, result, rest_joints: np.ndarray, seed: int = 0) -> dict[str, np.ndarray]:
    """(24, 2) median and p95 degrees per SMPL joint between `result` and the imports of
    `motion` re-expressed in random local joint frames, with its T-pose kept and without."""
    out = {}
    jm = detect_joint_map(motion.joint_names, motion.path)
    for key, keep in (("kept", True), ("none", False)):
        frames = random_frames(len(motion.joint_names), seed=seed + keep)
        other = retarget(reframe(motion, frames, keep_reference=keep), rest_joints, jm)
        diff = rotation_angle(np.swapaxes(result.rotations, -1, -2) @ other.rotations)
        out[key] = np.stack([np.median(diff, 0), np.percentile(diff, 95, 0)], axis=1)
    return out


def asf_against_bvh(motion, result, rest_joints: np.ndarray) -> np.ndarray:
    """(24, 2) median and p95 degrees per SMPL joint between an ASF/AMC import and the import
    of the same motion written as a BVH file and read back (the other reader, its units, Euler
    angles and rest-pose handling)."""
    import tempfile
    from pathlib import Path

    from h4d.motion.bvh import read_bvh, write_bvh

    with tempfile.TemporaryDirectory() as tmp:
        other = read_bvh(write_bvh(motion, Path(tmp) / "motion.bvh"), fps=motion.fps)
    converted = retarget(other, rest_joints, detect_joint_map(other.joint_names, other.path))
    diff = rotation_angle(np.swapaxes(result.rotations, -1, -2) @ converted.rotations)
    return np.stack([np.median(diff, 0), np.percentile(diff, 95, 0)], axis=1)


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
    # Aimed bones must follow the source; the others carry constant rest-pose differences.
    bones = {k: v for k, v in c.bone_error.items() if k in c.aimed}
    worst = max(bones.items(), key=lambda kv: kv[1][0], default=None)
    if worst and worst[1][0] > 1.0:
        c.problems.append(f"bone {worst[0]} off by {worst[1][0]:.1f} deg on average")
    if c.jumps:
        shown = ", ".join(c.jump_list[:4]) + (", ..." if len(c.jump_list) > 4 else "")
        c.problems.append(
            f"{c.jumps} joint rotations jump > {JUMP_DEG:g} deg between frames, in the source "
            f"and not a short spike ({shown})"
        )
    # twist (hinge axis, foot against knee); bending backwards is judged below, more strictly
    if c.limbs:
        c.problems.extend(p for p in limb_problems(c.limbs) if "backwards" not in p)
    if c.knee_back_frac > 0.01:
        c.problems.append(f"knee bends backwards > {HYPEREXTEND_DEG:g} deg in {100 * c.knee_back_frac:.1f}% of frames")
    if c.elbow_back_frac > 0.01:
        c.problems.append(
            f"elbow bends backwards > {HYPEREXTEND_DEG:g} deg in {100 * c.elbow_back_frac:.1f}% of frames"
        )
    if c.sunk_frac > 0.05:
        c.problems.append(f"feet below ground (< {100 * SINK_M:.0f} cm) in {100 * c.sunk_frac:.0f}% of frames")
    if np.isfinite(c.slide_source) and c.slide_target > c.slide_source + SLIDE_EXTRA_MPS:
        c.problems.append(
            f"planted feet slide more than the source's ({c.slide_target:.3f} vs {c.slide_source:.3f} m/s)"
        )
    if np.isfinite(c.height_p95) and c.height_p95 > HEIGHT_P95_M:
        c.problems.append(f"planted feet off their flat-foot height by {100 * c.height_p95:.1f} cm (p95)")


def check_all(
    data_root=None, fps_out: float = 30.0, trials: list[str] | None = None, rest_joints: np.ndarray | None = None
) -> list[TrialCheck]:
    rest = default_rest_joints() if rest_joints is None else rest_joints
    available = cmu_trials(data_root)
    if trials is not None:
        unknown = sorted(set(trials) - {e.trial for e in available})
        if unknown:
            from h4d.errors import InputError

            examples = ", ".join(e.trial for e in available[:3])
            raise InputError(
                f"no such trial(s) {', '.join(unknown)} in the data ({len(available)} trials, e.g. {examples})",
                data_root,
            )
    entries = [e for e in available if trials is None or e.trial in trials]
    if not entries:
        from h4d.errors import InputError

        raise InputError("no motion trials to check", data_root)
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


@dataclass
class BoneStats:
    kind: str
    mean: float
    p5: float
    p50: float
    p95: float
    max: float
    raw_mean: float  # against the source before glitch repair
    frames: int


def bone_distribution(results: list[TrialCheck]) -> dict[str, BoneStats]:
    """Per SMPL bone over all trials (frame-weighted): mean, percentiles (0.1 deg bins), max."""
    table = bone_error_table(results)
    out = {}
    for label, (mean, mx, n) in table.items():
        hist = sum(r.bone_hist[label] for r in results if label in r.bone_hist)
        cdf = np.cumsum(hist) / max(1, hist.sum())
        pct = [
            float(HIST_BINS[min(len(cdf) - 1, np.searchsorted(cdf, q))]) for q in (0.05, 0.5, 0.95)
        ]  # bin lower edges
        raw = sum(r.bone_raw_mean[label] * r.bone_error[label][2] for r in results if label in r.bone_raw_mean) / n
        kinds = {r.bone_kind[label] for r in results if label in r.bone_kind}
        out[label] = BoneStats("/".join(sorted(kinds)), mean, *pct, mx, raw, n)
    return out
