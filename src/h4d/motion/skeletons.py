"""Which source joint drives each SMPL joint, per known skeleton, or from a joint-map file.

A map names, for SMPL joints, the source joint whose rotation drives it. The SMPL bone
from a joint to its child is aimed where the source bone between the two mapped source
joints points (`aim` overrides the far end where a chain is shorter than SMPL's, e.g. two
spine joints for SMPL's three). Unmapped SMPL joints keep their parent's orientation.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from h4d.body.joints import SMPL_JOINT_NAMES
from h4d.errors import InputError


@dataclass(frozen=True)
class JointMap:
    name: str
    joints: dict[str, str]  # SMPL joint name -> source joint name
    aim: dict[str, str] = field(default_factory=dict)  # SMPL joint -> source joint its bone points to


def _sided(common: dict[str, str], left: dict[str, str], right: dict[str, str]) -> dict[str, str]:
    out = dict(common)
    out.update({f"left_{k}": v for k, v in left.items()})
    out.update({f"right_{k}": v for k, v in right.items()})
    return out


def _limbs(l: str, r: str, names: dict[str, str]) -> tuple[dict[str, str], dict[str, str]]:
    """Left/right limb maps from a template whose values contain '{s}' for the side."""
    return ({k: v.format(s=l) for k, v in names.items()}, {k: v.format(s=r) for k, v in names.items()})


_ASF_LIMBS = _limbs(
    "l",
    "r",
    {
        "hip": "{s}femur",
        "knee": "{s}tibia",
        "ankle": "{s}foot",
        "foot": "{s}toes",
        "collar": "{s}clavicle",
        "shoulder": "{s}humerus",
        "elbow": "{s}radius",
        "wrist": "{s}wrist",
        "hand": "{s}hand",
    },
)
CMU_ASF = JointMap(
    "cmu-asf",
    _sided(
        {
            "pelvis": "root",
            "spine1": "lowerback",
            "spine2": "upperback",
            "spine3": "thorax",
            "neck": "lowerneck",
            "head": "head",
        },
        *_ASF_LIMBS,
    ),
)

_DAZ_LIMBS = _limbs(
    "l",
    "r",
    {
        "hip": "{s}Thigh",
        "knee": "{s}Shin",
        "ankle": "{s}Foot",
        "foot": "{s}Foot_end",
        "collar": "{s}Collar",
        "shoulder": "{s}Shldr",
        "elbow": "{s}ForeArm",
        "wrist": "{s}Hand",
        "hand": "{s}Mid1",
    },
)
CGSPEED_DAZ = JointMap(
    "cgspeed-daz",
    _sided(
        {"pelvis": "hip", "spine1": "abdomen", "spine2": "chest", "spine3": "chest", "neck": "neck", "head": "head"},
        *_DAZ_LIMBS,
    ),
    aim={"spine2": "neck"},
)

_MB_LIMBS = _limbs(
    "Left",
    "Right",
    {
        "hip": "{s}UpLeg",
        "knee": "{s}Leg",
        "ankle": "{s}Foot",
        "foot": "{s}ToeBase",
        "collar": "{s}Shoulder",
        "shoulder": "{s}Arm",
        "elbow": "{s}ForeArm",
        "wrist": "{s}Hand",
        "hand": "{s}FingerBase",
    },
)
CGSPEED_MB = JointMap(
    "cgspeed-motionbuilder",
    _sided(
        {
            "pelvis": "Hips",
            "spine1": "LowerBack",
            "spine2": "Spine",
            "spine3": "Spine1",
            "neck": "Neck",
            "head": "Head",
        },
        *_MB_LIMBS,
    ),
    aim={"spine3": "Neck1"},
)

_MB_LOWER_LIMBS = _limbs(
    "l",
    "r",
    {
        "hip": "{s}hip",
        "knee": "{s}knee",
        "ankle": "{s}foot",
        "collar": "{s}collar",
        "shoulder": "{s}shoulder",
        "elbow": "{s}elbow",
        "wrist": "{s}hand",
    },
)
CGSPEED_MB_LOWER = JointMap(
    "cgspeed-motionbuilder-lowercase",
    _sided(
        {
            "pelvis": "hip",
            "spine1": "lowerback",
            "spine2": "abdomen",
            "spine3": "chest",
            "neck": "neck",
            "head": "head",
            "left_foot": "lefttoebase",
            "right_foot": "righttoebase",
            "left_hand": "lefthandindex1",
            "right_hand": "righthandindex1",
        },
        *_MB_LOWER_LIMBS,
    ),
    aim={"spine3": "neck1"},
)

_MAX_LIMBS = _limbs(
    "Left",
    "Right",
    {
        "hip": "{s}Hip",
        "knee": "{s}Knee",
        "ankle": "{s}Ankle",
        "foot": "{s}Toe",
        "collar": "{s}Collar",
        "shoulder": "{s}Shoulder",
        "elbow": "{s}Elbow",
        "wrist": "{s}Wrist",
    },
)
CGSPEED_3DSMAX = JointMap(
    "cgspeed-3dsmax",
    _sided(
        {
            "pelvis": "Hips",
            "spine1": "lowerback",
            "spine2": "Chest",
            "spine3": "Chest2",
            "neck": "lowerneck",
            "head": "Head",
            "left_hand": "LFingers",
            "right_hand": "RFingers",
        },
        *_MAX_LIMBS,
    ),
    aim={"spine3": "Neck"},
)

_MH_LIMBS = _MB_LOWER_LIMBS  # the MakeHuman-style files name their limbs like the lower-case MotionBuilder ones
MAKEHUMAN_165 = JointMap(
    "makehuman-165",
    _sided(
        {
            "pelvis": "hip",
            "spine1": "abdomen",
            "spine2": "chest",
            "spine3": "chest",
            "neck": "neck",
            "head": "head",
            "left_foot": "toe3-1.l",
            "right_foot": "toe3-1.r",
            "left_hand": "finger3-1.l",
            "right_hand": "finger3-1.r",
        },
        *_MH_LIMBS,
    ),
    aim={"spine2": "neck"},
)

# Order matters: the first map whose joints all exist wins (makehuman before the
# lower-case MotionBuilder map, which lacks only lowerback/lefttoebase there).
BUILTIN_MAPS: tuple[JointMap, ...] = (CMU_ASF, CGSPEED_DAZ, CGSPEED_MB, CGSPEED_3DSMAX, MAKEHUMAN_165, CGSPEED_MB_LOWER)


def detect_joint_map(joint_names: list[str], path: str | Path | None = None) -> JointMap:
    """The built-in map whose source joints all exist in `joint_names` (case-insensitive)."""
    have = {n.lower() for n in joint_names}
    for jm in BUILTIN_MAPS:
        if all(v.lower() in have for v in jm.joints.values()) and all(v.lower() in have for v in jm.aim.values()):
            return jm
    raise InputError(
        "unknown skeleton (joints "
        + ", ".join(joint_names[:8])
        + ", ...): pass a joint-map file (YAML/JSON, SMPL joint -> source joint)",
        path,
    )


REQUIRED_JOINTS = ("pelvis", "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle")


def frozen_joints(joint_map: JointMap) -> list[str]:
    """SMPL joints the map leaves out although their parent is mapped: they keep their rest
    pose against the parent (a frozen wrist, a stiff neck). The importer says so."""
    from h4d.body.joints import SMPL_PARENTS

    return [
        name
        for j, name in enumerate(SMPL_JOINT_NAMES)
        if name not in joint_map.joints and j > 0 and SMPL_JOINT_NAMES[SMPL_PARENTS[j]] in joint_map.joints
    ]


def load_joint_map(path: str | Path) -> JointMap:
    """Read a joint map: a mapping SMPL joint name -> source joint name, optionally with
    an `aim:` mapping (SMPL joint -> source joint its bone points to)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
        data = json.loads(text) if path.suffix.lower() == ".json" else yaml.safe_load(text)
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read joint map: {exc}", path) from None
    except (json.JSONDecodeError, yaml.YAMLError) as exc:
        line = getattr(exc, "lineno", None) or (getattr(getattr(exc, "problem_mark", None), "line", -1) + 1 or None)
        raise InputError(
            f"joint map is not valid {'JSON' if path.suffix.lower() == '.json' else 'YAML'}: {exc}", path, line
        ) from None
    if not isinstance(data, dict):
        raise InputError("joint map must be a mapping of SMPL joint names to source joint names", path)
    aim = data.pop("aim", {}) or {}
    for section in (data, aim):
        if not isinstance(section, dict):
            raise InputError("'aim' must be a mapping", path)
        for key, value in section.items():
            if key not in SMPL_JOINT_NAMES:
                raise InputError(f"{key!r} is not an SMPL joint name ({', '.join(SMPL_JOINT_NAMES)})", path)
            if not isinstance(value, str) or not value:
                raise InputError(f"source joint for {key!r} must be a name", path)
    missing = [n for n in REQUIRED_JOINTS if n not in data]
    if missing:
        raise InputError(
            f"joint map must map {', '.join(repr(n) for n in missing)} (required: "
            f"{', '.join(REQUIRED_JOINTS)}: the root, and the legs that set the facing and the scale)",
            path,
        )
    return JointMap(
        f"file:{path.name}", {str(k): str(v) for k, v in data.items()}, {str(k): str(v) for k, v in aim.items()}
    )
