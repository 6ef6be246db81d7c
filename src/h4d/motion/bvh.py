"""BVH reader: any hierarchy and channel order, Y up, units detected from the skeleton's size."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from h4d.errors import InputError
from h4d.motion.fk import forward_kinematics
from h4d.body.rotations import euler_to_matrix
from h4d.motion.source import SourceMotion
from h4d.motion.units import detect_length_scale

_CHANNELS = {"xposition", "yposition", "zposition", "xrotation", "yrotation", "zrotation"}


class _Joint:
    def __init__(self, name: str, parent: int, line: int):
        self.name, self.parent, self.line = name, parent, line
        self.offset: list[float] | None = None
        self.channels: list[str] = []


def read_bvh(
    path: str | Path, length_scale: float | None = None, tpose_frame: bool | None = None, fps: float | None = None
) -> SourceMotion:
    """Read a BVH file into a `SourceMotion` (metres).

    length_scale: metres per file unit; None detects it from the skeleton's height.
    tpose_frame: frame 0 is an added T-pose (cgspeed files) to use as the reference and
    drop; None decides from the file: cgspeed's added frame has exactly zero root rotation.
    fps: overrides the declared Frame Time.
    """
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8", errors="strict").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read BVH file: {exc}", path) from None
    joints, motion_line = _parse_hierarchy(lines, path)
    num_channels = sum(len(j.channels) for j in joints)
    frames, frame_time, first_data = _parse_motion_header(lines, motion_line, path)
    if fps is None and not MIN_FRAME_TIME <= frame_time <= MAX_FRAME_TIME:
        raise InputError(
            f"Frame Time {frame_time:g} s ({1 / frame_time:.3g} fps) is outside the plausible "
            f"{1 / MAX_FRAME_TIME:g}-{1 / MIN_FRAME_TIME:g} fps; give the real rate with --source-fps",
            path,
            motion_line + 3,
        )
    values = _parse_frames(lines, first_data, frames, num_channels, path)

    names = [j.name for j in joints]
    parents = np.array([j.parent for j in joints])
    offsets = np.array([j.offset for j in joints], dtype=np.float64)
    t = values.shape[0]
    rotations = np.broadcast_to(np.eye(3), (t, len(joints), 3, 3)).copy()
    root_translation = np.zeros((t, 3))
    local_translation = np.zeros((t, len(joints), 3))
    col = 0
    for k, joint in enumerate(joints):
        chans = joint.channels
        block = values[:, col : col + len(chans)]
        col += len(chans)
        rot_axes = [c[0] for c in chans if c.endswith("rotation")]
        rot_cols = [i for i, c in enumerate(chans) if c.endswith("rotation")]
        if rot_axes:
            rotations[:, k] = euler_to_matrix(block[:, rot_cols], "".join(rot_axes))
        for i, c in enumerate(chans):
            if c.endswith("position"):
                local_translation[:, k, "xyz".index(c[0])] = block[:, i]
    if np.any(local_translation[:, 1:]):
        # Rare: translation channels below the root. Fold them into per-frame offsets is not
        # representable in SourceMotion; refuse rather than silently drop them.
        bad = int(np.nonzero(np.any(local_translation[:, 1:] != 0, axis=(0, 2)))[0][0]) + 1
        raise InputError(
            f"joint {names[bad]!r} has animated position channels; only the root may", path, joints[bad].line
        )
    root_translation = local_translation[:, 0] + offsets[0]
    offsets_root = offsets.copy()
    offsets_root[0] = 0.0

    scale = length_scale
    if scale is None:
        rest_rot = np.broadcast_to(np.eye(3), (1, len(joints), 3, 3))
        _, rest_pos = forward_kinematics(rest_rot, offsets_root, parents)
        scale = detect_length_scale(rest_pos[0], path)
    declared_fps = 1.0 / frame_time
    notes = [f"length scale {scale:g} m per unit", f"declared {declared_fps:g} fps"]

    reference = None
    trans_scale = scale
    if tpose_frame is None:
        root_rot_cols = [i for i, c in enumerate(joints[0].channels) if c.endswith("rotation")]
        tpose_frame = t > 1 and bool(root_rot_cols) and bool(np.all(values[0, root_rot_cols] == 0.0))
    if tpose_frame:
        if t < 2:
            raise InputError("file has only its T-pose frame, no motion", path)
        reference = rotations[0]
        trans_scale = _translation_scale(reference, offsets_root, parents, root_translation[0], scale, notes, path)
        rotations, root_translation = rotations[1:], root_translation[1:]
        notes.append("frame 0 is an added T-pose: used as reference and dropped")
    return SourceMotion(
        joint_names=names,
        parents=parents,
        offsets=offsets_root * scale,
        rotations=rotations,
        root_translation=root_translation * trans_scale,
        fps=float(fps or declared_fps),
        path=path,
        reference=reference,
        reference_kind="tpose" if tpose_frame else "rest",
        kind="bvh",
        notes=notes,
    )


def _translation_scale(
    reference: np.ndarray,
    offsets: np.ndarray,
    parents: np.ndarray,
    root_position: np.ndarray,
    scale: float,
    notes: list[str],
    path: Path,
) -> float:
    """Metres per unit of the root translation channels.

    Some conversions store offsets and root positions in different units (102_01: root in
    CMU units, offsets about 10x larger). In the added T-pose the subject stands on the
    floor, so the root height must match the skeleton's hip height; if it is off by more
    than 1.5x, rescale the translation to the skeleton's units so the two agree.
    """
    _, pos = forward_kinematics(reference[None], offsets, parents)
    standing = float(pos[0, 0, 1] - pos[0, :, 1].min())
    height = float(root_position[1])
    if standing <= 0 or height <= 0:
        return scale
    ratio = height / standing
    if 1 / 1.5 <= ratio <= 1.5:
        return scale
    if not 1e-3 <= ratio <= 1e3:  # unit mix-ups are 2.54x to 100x; 1e30x is not a unit
        raise InputError(
            f"the T-pose frame's root stands {ratio:.3g} times the skeleton's hip height: "
            "the root positions are not in any length unit of the skeleton",
            path,
        )
    notes.append(
        f"root translation unit differs from the offsets' by {1 / ratio:.4g}x; rescaled to stand the T-pose on the floor"
    )
    return scale * standing / height


def _parse_hierarchy(lines: list[str], path: Path) -> tuple[list[_Joint], int]:
    joints: list[_Joint] = []
    stack: list[int] = []  # joint index per open brace
    end_sites: set[int] = set()
    pending: _Joint | None = None
    pending_end: tuple[int, int] | None = None
    i = 0
    if not lines or lines[0].strip().upper() != "HIERARCHY":
        raise InputError("not a BVH file: first line is not HIERARCHY", path, 1)
    for i in range(1, len(lines)):
        tokens = lines[i].split()
        lineno = i + 1
        if not tokens:
            continue
        key = tokens[0].upper()
        if key in ("ROOT", "JOINT"):
            if (key == "ROOT") != (not stack) or (stack and stack[-1] in end_sites):
                raise InputError(f"{tokens[0]} in the wrong place", path, lineno)
            if len(tokens) < 2:
                raise InputError(f"{tokens[0]} without a name", path, lineno)
            name = " ".join(tokens[1:])
            if any(j.name == name for j in joints):
                raise InputError(f"joint name {name!r} used twice", path, lineno)
            pending = _Joint(name, stack[-1] if stack else -1, lineno)
        elif key == "END":
            if not stack or stack[-1] in end_sites:
                raise InputError("End Site outside a joint", path, lineno)
            pending_end = (stack[-1], lineno)
        elif key == "{":
            if pending is not None:
                joints.append(pending)
                stack.append(len(joints) - 1)
                pending = None
            elif pending_end is not None:
                parent, ln = pending_end
                end = _Joint(f"{joints[parent].name}_end", parent, ln)
                joints.append(end)
                end_sites.add(len(joints) - 1)
                stack.append(len(joints) - 1)
                pending_end = None
            else:
                raise InputError("'{' without a joint", path, lineno)
        elif key == "}":
            if not stack:
                raise InputError("unbalanced '}'", path, lineno)
            closed = joints[stack.pop()]
            if closed.offset is None:
                raise InputError(f"joint {closed.name!r} has no OFFSET", path, closed.line)
        elif key == "OFFSET":
            if not stack:
                raise InputError("OFFSET outside a joint", path, lineno)
            joint = joints[stack[-1]]
            joint.offset = _floats(tokens[1:], 3, path, lineno, "OFFSET")
        elif key == "CHANNELS":
            if not stack or stack[-1] in end_sites:
                raise InputError("CHANNELS outside a joint", path, lineno)
            try:
                n = int(tokens[1])
            except (IndexError, ValueError):
                raise InputError("CHANNELS needs a count", path, lineno) from None
            chans = [c.lower() for c in tokens[2:]]
            if len(chans) != n:
                raise InputError(f"CHANNELS declares {n} channels but lists {len(chans)}", path, lineno)
            unknown = [c for c in chans if c not in _CHANNELS]
            if unknown:
                raise InputError(f"unknown channel {unknown[0]!r}", path, lineno)
            joints[stack[-1]].channels = chans
        elif key == "MOTION":
            if stack:
                raise InputError("MOTION before the hierarchy is closed", path, lineno)
            if not joints:
                raise InputError("empty hierarchy", path, lineno)
            return joints, i
        else:
            raise InputError(f"unexpected {tokens[0]!r} in the hierarchy", path, lineno)
    raise InputError("file ends inside the hierarchy (no MOTION section)", path, len(lines))


MIN_FRAME_TIME, MAX_FRAME_TIME = 1e-4, 1.0  # 10000 fps .. 1 fps: anything else is a broken header


def _parse_motion_header(lines: list[str], motion_line: int, path: Path) -> tuple[int, float, int]:
    def field(i: int, label: str) -> str:
        if i >= len(lines):
            raise InputError(f"file ends before '{label}'", path, len(lines))
        text = lines[i].strip()
        if not text.lower().startswith(label.lower()):
            raise InputError(f"expected '{label}'", path, i + 1)
        return text[len(label) :].strip()

    frames_text = field(motion_line + 1, "Frames:")
    time_text = field(motion_line + 2, "Frame Time:")
    try:
        frames = int(frames_text)
    except ValueError:
        raise InputError(f"bad frame count {frames_text!r}", path, motion_line + 2) from None
    try:
        frame_time = float(time_text)
    except ValueError:
        raise InputError(f"bad frame time {time_text!r}", path, motion_line + 3) from None
    if frames <= 0:
        raise InputError("no frames", path, motion_line + 2)
    if not (np.isfinite(frame_time) and frame_time > 0):
        raise InputError(f"frame time {frame_time} is not positive", path, motion_line + 3)
    return frames, frame_time, motion_line + 3


def _parse_frames(lines: list[str], first: int, frames: int, channels: int, path: Path) -> np.ndarray:
    rows = [line.split() for line in lines[first:]]
    while rows and not rows[-1]:
        rows.pop()
    if len(rows) < frames:
        raise InputError(f"truncated: header says {frames} frames, file has {len(rows)}", path, len(lines))
    if len(rows) > frames:
        raise InputError(f"{len(rows) - frames} lines after the {frames} declared frames", path, first + frames + 1)
    for i, row in enumerate(rows):
        if len(row) != channels:
            raise InputError(f"frame has {len(row)} values, the hierarchy needs {channels}", path, first + i + 1)
    try:
        values = np.array(rows, dtype=np.float64)
    except ValueError:
        for i, row in enumerate(rows):
            try:
                np.array(row, dtype=np.float64)
            except ValueError:
                raise InputError("frame has a value that is not a number", path, first + i + 1) from None
        raise
    if not np.all(np.isfinite(values)):
        i = int(np.nonzero(~np.all(np.isfinite(values), axis=1))[0][0])
        raise InputError("frame has NaN or infinite values", path, first + i + 1)
    return values.reshape(frames, channels)


def _floats(tokens: list[str], n: int, path: Path, line: int, what: str) -> list[float]:
    if len(tokens) != n:
        raise InputError(f"{what} needs {n} numbers, got {len(tokens)}", path, line)
    try:
        values = [float(t) for t in tokens]
    except ValueError:
        raise InputError(f"{what} has a value that is not a number", path, line) from None
    if not all(np.isfinite(values)):
        raise InputError(f"{what} has NaN or infinite values", path, line)
    return values


def write_bvh(
    motion: SourceMotion, path: str | Path, reference_frame: bool = False, units_per_m: float = 100.0
) -> Path:
    """Write a `SourceMotion` as BVH (ZYX rotation channels, the root with position
    channels, joints named "<parent>_end" with no children as End Sites), atomically.

    reference_frame: prepend the reference pose as frame 0 (cgspeed's convention for an
    added T-pose). read_bvh reads the file back to the same motion."""
    from scipy.spatial.transform import Rotation

    from h4d.io import atomic_path

    path = Path(path)
    children = {j: [c for c, p in enumerate(motion.parents) if p == j] for j in range(len(motion.joint_names))}
    ends = {
        j
        for j, name in enumerate(motion.joint_names)
        if name.endswith("_end") and not children[j] and motion.parents[j] >= 0
    }
    lines = ["HIERARCHY"]

    def emit(j: int, depth: int) -> None:
        pad = "  " * depth
        offset = " ".join(f"{v * units_per_m:.6f}" for v in motion.offsets[j])
        if j in ends:
            lines.extend([f"{pad}End Site", pad + "{", f"{pad}  OFFSET {offset}", pad + "}"])
            return
        lines.append(f"{pad}{'ROOT' if depth == 0 else 'JOINT'} {motion.joint_names[j]}")
        lines.extend([pad + "{", f"{pad}  OFFSET {offset}"])
        position = "Xposition Yposition Zposition " if depth == 0 else ""
        lines.append(f"{pad}  CHANNELS {6 if depth == 0 else 3} {position}Zrotation Yrotation Xrotation")
        for c in children[j]:
            emit(c, depth + 1)
        lines.append(pad + "}")

    emit(0, 0)
    rotations, trans = motion.rotations, motion.root_translation
    if reference_frame:
        rotations = np.concatenate([motion.reference[None], rotations])
        trans = np.concatenate([trans[:1], trans])
    animated = [j for j in range(len(motion.joint_names)) if j not in ends]
    # euler_to_matrix's "zyx" is R = Rz Ry Rx, scipy's intrinsic "ZYX"
    angles = Rotation.from_matrix(rotations[:, animated].reshape(-1, 3, 3)).as_euler("ZYX", degrees=True)
    angles = angles.reshape(len(rotations), -1)
    values = np.concatenate([trans * units_per_m, angles], axis=1)
    lines.extend(["MOTION", f"Frames: {len(values)}", f"Frame Time: {1.0 / motion.fps:.8f}"])
    lines.extend(" ".join(f"{v:.6f}" for v in row) for row in values)
    with atomic_path(path) as tmp:
        Path(tmp).write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
