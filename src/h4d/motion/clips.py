"""Public entry points: read any supported motion file and turn it into an SMPL clip.

`load_clip(path or CMU trial id, data_root, fps=30, rest_joints=...)` -> `Clip`;
`cmu_trials(data_root)` lists data/cmu from MANIFEST.tsv and SPLIT.tsv.
"""

from __future__ import annotations

import csv
import functools
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from h4d.errors import InputError
from h4d.body.joints import SMPL_PARENTS
from h4d.motion.asfamc import read_amc
from h4d.motion.bvh import read_bvh
from h4d.motion.framerates import decided_fps
from h4d.motion.fk import smpl_forward_kinematics
from h4d.motion.glitches import driving_joints, repair_glitches
from h4d.motion.limbs import limb_problems, limb_report
from h4d.motion.resample import resample
from h4d.motion.retarget import Retargeted, retarget
from h4d.body.rotations import matrix_to_axis_angle, unwrap_axis_angle
from h4d.motion.skeletons import JointMap, detect_joint_map, frozen_joints, load_joint_map
from h4d.motion.smpl_sources import read_amass, read_cape
from h4d.motion.source import SourceMotion
from h4d.motion.tpose import with_reference
from h4d.paths import find_shared_data, shared_data_candidates

# What the import gives for the same file changes with this number (a build of the dataset records
# it, so `h4d run` rebuilds and `--resume` refuses a folder made by another): 1 for h4d 0.1.0's first builds;
# 2 since (the ankles' twist from the knee hinge with a T-pose too, the pelvis's up and
# the head's pitch from the world's up without one).
IMPORT_VERSION = 2

_TRIAL_ID = re.compile(r"^\d{2,3}_\d{2}$")


@dataclass
class Clip:
    poses: np.ndarray  # (T, 72) float32 SMPL axis-angle
    trans: np.ndarray  # (T, 3) float32 metres; pelvis = rest_joints[0] + trans, floor at y = 0
    fps: float
    trial: str | None
    subject: str | None
    source: Path | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def num_frames(self) -> int:
        return int(self.poses.shape[0])


@dataclass(frozen=True)
class CmuTrial:
    trial: str
    subject: str
    path: Path
    split: str
    format: str
    declared_fps: float
    asf: Path | None

    def __iter__(self):  # unpacks as (trial, subject, path, split)
        return iter((self.trial, self.subject, self.path, self.split))


def resolve_data_root(data_root: str | Path | None = None) -> Path:
    """The raw data folder by h4d.paths' rule (an explicit path, else $H4D_SHARED_DATA, else
    ../shared/data); an InputError naming what was tried when it is not there."""
    found = find_shared_data(data_root)
    if found is None:
        tried = shared_data_candidates(data_root)
        raise InputError("data folder not found (tried " + ", ".join(str(c) for c in tried) + ")", tried[0])
    return found


def trial_and_subject(stem: str) -> tuple[str, str]:
    """A CMU-style file stem 'SS_TT' (any zero padding) -> (trial, subject) as the manifest
    writes them: '002_01' -> ('02_01', '02'), '86_04' -> ('86_04', '86')."""
    subject, _, number = stem.partition("_")
    subject = f"{int(subject):02d}" if subject.isdigit() else subject
    number = f"{int(number):02d}" if number.isdigit() else number
    return f"{subject}_{number}", subject


def cmu_trials(data_root: str | Path | None = None) -> list[CmuTrial]:
    """Every trial of data/cmu/MANIFEST.tsv with its split from SPLIT.tsv, in manifest order."""
    cmu = resolve_data_root(data_root) / "cmu"
    manifest = _read_tsv(cmu / "MANIFEST.tsv", ("trial", "subject", "format", "fps"))
    splits = {row["trial"]: row["split"] for row in _read_tsv(cmu / "SPLIT.tsv", ("trial", "split"))}
    out = []
    for line, row in enumerate(manifest, start=2):
        trial, subject, fmt = row["trial"], row["subject"], row["format"].lower()
        if trial not in splits:
            raise InputError(f"trial {trial} has no split in SPLIT.tsv", cmu / "MANIFEST.tsv", line)
        try:
            declared = float(row["fps"])
        except ValueError:
            raise InputError(f"bad fps {row['fps']!r}", cmu / "MANIFEST.tsv", line) from None
        if fmt == "asf/amc":
            path, asf = cmu / "asfamc" / subject / f"{trial}.amc", cmu / "asfamc" / subject / f"{subject}.asf"
        elif fmt == "bvh":
            path, asf = cmu / "bvh" / subject / f"{trial}.bvh", None
        else:
            raise InputError(f"unknown format {row['format']!r}", cmu / "MANIFEST.tsv", line)
        out.append(CmuTrial(trial, subject, path, splits[trial], fmt, declared, asf))
    return out


def _read_tsv(path: Path, required: tuple[str, ...]) -> list[dict[str, str]]:
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.DictReader(f, delimiter="\t"))
    except OSError as exc:
        raise InputError(f"cannot read: {exc}", path) from None
    if not rows:
        raise InputError("empty table", path)
    missing = [c for c in required if c not in rows[0]]
    if missing:
        raise InputError(f"missing column(s) {', '.join(missing)}", path, 1)
    for i, row in enumerate(rows, start=2):
        if any(row.get(c) in (None, "") for c in required):
            raise InputError("row has empty required fields", path, i)
    return rows


def read_motion(
    path: str | Path,
    asf: str | Path | None = None,
    fps: float | None = None,
    pelvis: np.ndarray | None = None,
    length_scale: float | None = None,
    tpose_frame: bool | None = None,
) -> SourceMotion:
    """Any supported file -> SourceMotion: .bvh, .amc (+ its .asf), AMASS .npz, CAPE folder.
    tpose_frame: BVH only, see `read_bvh` (None: recognise cgspeed's added T-pose frame)."""
    path = Path(path)
    if not path.exists():
        raise InputError("no such file or folder", path)
    if path.is_dir():
        return read_cape(path, **({"fps": fps} if fps else {}))
    suffix = path.suffix.lower()
    if suffix == ".bvh":
        return read_bvh(path, length_scale=length_scale, fps=fps, tpose_frame=tpose_frame)
    if suffix == ".amc":
        asf_path = Path(asf) if asf else _find_asf(path)
        return read_amc(path, asf_path, **({"fps": fps} if fps else {}))
    if suffix == ".npz":
        return read_amass(path, pelvis=pelvis, fps=fps)
    raise InputError("unsupported motion format (use .bvh, .amc, AMASS .npz or a CAPE folder)", path)


def _find_asf(amc: Path) -> Path:
    subject = amc.stem.split("_")[0]
    same = amc.with_name(f"{subject}.asf")
    if same.exists():
        return same
    others = sorted(amc.parent.glob("*.asf"))
    if len(others) == 1:
        return others[0]
    raise InputError("cannot find the ASF skeleton for this AMC (pass asf=...)", amc)


@functools.lru_cache(maxsize=2)
def _default_rest_joints(body: str = "open-smpl") -> np.ndarray:
    from h4d.body.model import BodyModel

    return BodyModel.load(body).rest_joints().detach().cpu().numpy()[0].astype(np.float64)


def default_rest_joints() -> np.ndarray:
    """T-pose joints (24, 3) of the open-smpl body at mean shape."""
    return _default_rest_joints().copy()


def import_motion(
    path_or_trial: str | Path,
    data_root: str | Path | None = None,
    rest_joints: np.ndarray | None = None,
    joint_map: JointMap | str | Path | None = None,
    source_fps: float | None = None,
    repair: bool = True,
    reference_frame: int | None = None,
    tpose: str | Path | None = None,
    reference: str = "auto",
) -> tuple[SourceMotion, Retargeted, str | None, str | None]:
    """Read and retarget at the source rate: (source, retargeted, trial, subject).

    repair: slerp across short rotation spikes of the source joints that drive SMPL
    (`h4d.motion.glitches`); the returned source then holds the repaired rotations, with
    the originals in `unrepaired` and the runs in `glitches`.
    reference_frame / tpose: the source's T-pose is that frame / the first frame of that
    file (`h4d.motion.tpose`); reference: "auto", "pose" or "infer" (`retarget`)."""
    if source_fps is not None and not (np.isfinite(source_fps) and 0 < source_fps <= 10_000):
        raise InputError(
            f"the source frame rate must be a positive number of frames per second (at most 10000), got {source_fps}",
            path_or_trial,
        )
    trial = subject = None
    text = str(path_or_trial)
    asf = None
    if _TRIAL_ID.match(text) and not Path(text).exists():
        by_id = {t.trial: t for t in cmu_trials(data_root)}
        if text not in by_id:
            raise InputError(f"trial {text} is not in data/cmu/MANIFEST.tsv")
        entry = by_id[text]
        trial, subject, path, asf = entry.trial, entry.subject, entry.path, entry.asf
        if source_fps is None:
            source_fps, _ = decided_fps(trial, entry.declared_fps)
    else:
        path = Path(path_or_trial)
    rest = default_rest_joints() if rest_joints is None else np.asarray(rest_joints, dtype=np.float64)
    # a frame or file the user names is the reference: no frame is taken out as an added T-pose
    named = reference_frame is not None or tpose is not None
    motion = read_motion(path, asf=asf, fps=source_fps, pelvis=rest[0], tpose_frame=False if named else None)
    if trial is not None:
        motion.notes.append(decided_fps(trial, motion.fps)[1])
    jm = load_joint_map(joint_map) if isinstance(joint_map, (str, Path)) else joint_map
    used = None if motion.smpl_native else jm or detect_joint_map(motion.joint_names, motion.path)
    motion = with_reference(motion, used, reference_frame, tpose)
    if repair:
        driving = None if used is None else driving_joints(motion, [*used.joints.values(), *used.aim.values()])
        motion, _ = repair_glitches(motion, driving)
    result = retarget(motion, rest, used, reference=reference)
    motion.notes.extend(result.notes)
    if not motion.smpl_native:
        _, posed = smpl_forward_kinematics(result.rotations, rest, SMPL_PARENTS, result.trans)
        motion.notes.extend(f"warning: {p}" for p in limb_problems(limb_report(result.rotations, posed)))
        frozen = frozen_joints(used)
        if frozen:
            motion.notes.append(
                f"warning: joint map {used.name} leaves {', '.join(frozen)} unmapped: they keep their "
                "rest pose against their parent"
            )
    return motion, result, trial, subject


def load_clip(
    path_or_trial: str | Path,
    data_root: str | Path | None = None,
    fps: float = 30.0,
    rest_joints: np.ndarray | None = None,
    joint_map: JointMap | str | Path | None = None,
    source_fps: float | None = None,
    reference_frame: int | None = None,
    tpose: str | Path | None = None,
    reference: str = "auto",
) -> Clip:
    """Import a motion (file path or CMU trial id like "01_01") as an SMPL clip at `fps`.

    rest_joints (24, 3): the target body's T-pose joints (default: open-smpl, mean shape);
    they set the bone alignment and the scale of the root translation.
    source_fps overrides the source's frame rate (default: framerates.py for CMU trials,
    else the file's).
    """
    motion, result, trial, subject = import_motion(
        path_or_trial,
        data_root,
        rest_joints,
        joint_map,
        source_fps,
        reference_frame=reference_frame,
        tpose=tpose,
        reference=reference,
    )
    rotations, trans = resample(result.rotations, result.trans, result.fps, fps)
    # continuous over time (no jumps at pi), which the LMM's axis-angle deltas need
    poses = unwrap_axis_angle(matrix_to_axis_angle(rotations)).reshape(-1, 72)
    if not (np.all(np.isfinite(poses)) and np.all(np.isfinite(trans))):
        raise InputError("retargeted motion contains NaN", motion.path)
    notes = [
        *motion.notes,
        f"joint map {result.joint_map}",
        f"translation scale {result.scale:.4f}",
        f"resampled {result.fps:g} -> {fps:g} fps",
    ]
    if trial is None and _TRIAL_ID.match(Path(path_or_trial).stem):
        trial, subject = trial_and_subject(Path(path_or_trial).stem)
    return Clip(poses.astype(np.float32), trans.astype(np.float32), float(fps), trial, subject, motion.path, notes)
