"""CMU ASF (skeleton) + AMC (motion) reader.

Each ASF bone becomes a joint at the bone's start; leaf bones get an extra "<bone>_end"
joint so every bone has a direction. In the ASF rest pose (all dofs zero) every bone frame
has the world orientation, so the rest pose itself is the reference (T-pose-like).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from h4d.errors import InputError
from h4d.body.rotations import euler_to_matrix
from h4d.motion.source import SourceMotion

AMC_DEFAULT_FPS = 120.0  # AMC stores no rate; CMU captured at 120 fps (see framerates.py)


@dataclass
class AsfBone:
    name: str
    direction: np.ndarray  # (3,) unit, world rest frame
    length: float
    axis: np.ndarray  # (3, 3) C: bone frame -> world rest frame
    dofs: list[str] = field(default_factory=list)  # e.g. ["rx", "ry", "rz"]
    line: int = 0


@dataclass
class AsfSkeleton:
    path: Path
    length_scale: float  # metres per unit
    angle_scale: float  # degrees per unit
    root_order: list[str]
    root_axis: np.ndarray
    root_position: np.ndarray
    bones: dict[str, AsfBone]
    children: dict[str, list[str]]


def _axis_matrix(angles_deg: np.ndarray, order: str) -> np.ndarray:
    # ASF "axis a b c XYZ": rotate about X first, then Y, then Z (R = Rz Ry Rx).
    by_axis = dict(zip("xyz", angles_deg))
    rev = order.lower()[::-1]
    return euler_to_matrix(np.array([by_axis[a] for a in rev]), rev)


def read_asf(path: str | Path) -> AsfSkeleton:
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError as exc:
        raise InputError(f"cannot read ASF file: {exc}", path) from None
    length_unit, angle = 1.0, "deg"
    root_order = ["tx", "ty", "tz", "rx", "ry", "rz"]
    root_axis_order, root_orientation, root_position = "xyz", np.zeros(3), np.zeros(3)
    bones: dict[str, AsfBone] = {}
    children: dict[str, list[str]] = {}
    section = None
    current: dict | None = None
    for i, raw in enumerate(lines):
        lineno = i + 1
        text = raw.split("#", 1)[0].strip()
        if not text:
            continue
        tokens = text.split()
        if tokens[0].startswith(":"):
            section = tokens[0][1:].lower()
            if section in ("version", "name", "documentation"):
                continue
            tokens = tokens[1:]
            if not tokens:
                continue
        key = tokens[0].lower()
        try:
            if section == "units":
                if key == "length":
                    length_unit = float(tokens[1])
                    if not (np.isfinite(length_unit) and 1e-3 <= length_unit <= 1e3):  # CMU: 0.45
                        raise InputError(
                            f":units length {tokens[1]} is not a plausible unit (1e-3 to 1e3 inverse inches)",
                            path,
                            lineno,
                        )
                elif key == "angle":
                    angle = tokens[1].lower()
            elif section == "root":
                if key == "order":
                    root_order = [t.lower() for t in tokens[1:]]
                elif key == "axis":
                    root_axis_order = tokens[1].lower()
                elif key == "position":
                    root_position = _floats(tokens[1:4], path, lineno)
                elif key == "orientation":
                    root_orientation = _floats(tokens[1:4], path, lineno)
            elif section == "bonedata":
                if key == "begin":
                    current = {"line": lineno}
                elif key == "end":
                    if current is None:
                        raise InputError("'end' without 'begin'", path, lineno)
                    bone = _make_bone(current, path, angle)
                    bones[bone.name] = bone
                    current = None
                elif current is not None:
                    if key == "name":
                        current["name"] = tokens[1]
                    elif key == "direction":
                        current["direction"] = _floats(tokens[1:4], path, lineno)
                    elif key == "length":
                        current["length"] = float(tokens[1])
                    elif key == "axis":
                        current["axis"] = (_floats(tokens[1:4], path, lineno), tokens[4] if len(tokens) > 4 else "XYZ")
                    elif key == "dof":
                        current["dof"] = [t.lower() for t in tokens[1:]]
            elif section == "hierarchy":
                if key in ("begin", "end"):
                    continue
                children.setdefault(tokens[0], []).extend(tokens[1:])
        except InputError:
            raise
        except (IndexError, ValueError):
            raise InputError(f"malformed {section} entry", path, lineno) from None
    if current is not None:
        raise InputError("file ends inside a bone definition", path, len(lines))
    if not bones:
        raise InputError("no :bonedata", path)
    if "root" not in children:
        raise InputError("no :hierarchy with a root", path)
    for parent, kids in children.items():
        for name in [parent, *kids]:
            if name != "root" and name not in bones:
                raise InputError(f"hierarchy names unknown bone {name!r}", path)
    _check_tree(children, path)
    scale = 0.0254 / length_unit  # CMU: lengths are in (1/length) inches
    angle_scale = 1.0 if angle.startswith("deg") else 180.0 / np.pi
    return AsfSkeleton(
        path=path,
        length_scale=scale,
        angle_scale=angle_scale,
        root_order=root_order,
        root_axis=_axis_matrix(root_orientation * angle_scale, root_axis_order),
        root_position=root_position * scale,
        bones=bones,
        children=children,
    )


def _check_tree(children: dict[str, list[str]], path: Path) -> None:
    """The hierarchy must be a tree under root: every bone with one parent, no cycle."""
    parent_of: dict[str, str] = {}
    for parent, kids in children.items():
        for kid in kids:
            if kid == "root" or kid in parent_of:
                raise InputError(
                    f"hierarchy gives bone {kid!r} two parents ({parent_of.get(kid, '-')!r} and {parent!r})", path
                )
            parent_of[kid] = parent
    seen, stack = set(), ["root"]
    while stack:
        bone = stack.pop()
        seen.add(bone)
        stack.extend(children.get(bone, []))
    loose = sorted(set(parent_of) - seen)
    if loose:
        raise InputError(f"hierarchy has a cycle or bones not under root: {', '.join(loose)}", path)


def _make_bone(d: dict, path: Path, angle: str) -> AsfBone:
    for key in ("name", "direction", "length"):
        if key not in d:
            raise InputError(f"bone has no {key!r}", path, d["line"])
    direction = np.asarray(d["direction"], dtype=np.float64)
    norm = np.linalg.norm(direction)
    if not norm > 0:
        raise InputError(f"bone {d['name']!r} has a zero direction", path, d["line"])
    length = float(d["length"])
    if not (np.isfinite(length) and length >= 0):
        raise InputError(
            f"bone {d['name']!r} has length {length:g}: a bone length is a finite number >= 0", path, d["line"]
        )
    angles, order = d.get("axis", (np.zeros(3), "XYZ"))
    scale = 1.0 if angle.startswith("deg") else 180.0 / np.pi
    dofs = d.get("dof", [])
    if any(x not in ("rx", "ry", "rz", "tx", "ty", "tz", "l") for x in dofs):
        raise InputError(f"bone {d['name']!r} has an unknown dof", path, d["line"])
    return AsfBone(
        name=d["name"],
        direction=direction / norm,
        length=length,
        axis=_axis_matrix(np.asarray(angles) * scale, order),
        dofs=dofs,
        line=d["line"],
    )


def read_amc(amc_path: str | Path, skeleton: AsfSkeleton | str | Path, fps: float = AMC_DEFAULT_FPS) -> SourceMotion:
    """Read an AMC motion against its ASF skeleton into a `SourceMotion` (metres, Y up)."""
    amc_path = Path(amc_path)
    asf = skeleton if isinstance(skeleton, AsfSkeleton) else read_asf(skeleton)
    # Joint order: root, then bones depth-first in hierarchy order, then end joints.
    names, parents, offsets, bone_of = ["root"], [-1], [np.zeros(3)], [None]

    def visit(bone_name: str, parent_index: int, parent_bone: AsfBone | None) -> None:
        bone = asf.bones[bone_name]
        names.append(bone_name)
        parents.append(parent_index)
        offsets.append(np.zeros(3) if parent_bone is None else parent_bone.direction * parent_bone.length)
        bone_of.append(bone)
        index = len(names) - 1
        kids = asf.children.get(bone_name, [])
        for kid in kids:
            visit(kid, index, bone)
        if not kids:
            names.append(f"{bone_name}_end")
            parents.append(index)
            offsets.append(bone.direction * bone.length)
            bone_of.append(None)

    for kid in asf.children["root"]:
        visit(kid, 0, None)

    frames = _parse_amc(amc_path, asf)
    t = len(frames)
    j = len(names)
    rotations = np.broadcast_to(np.eye(3), (t, j, 3, 3)).copy()
    root_vals = np.array([f["root"] for f in frames])
    order = asf.root_order
    trans = np.zeros((t, 3))
    root_rot_axes = []
    root_rot_cols = []
    for c, ch in enumerate(order):
        if ch.startswith("t"):
            trans[:, "xyz".index(ch[1])] = root_vals[:, c]
        else:
            root_rot_axes.append(ch[1])
            root_rot_cols.append(c)
    motion = euler_to_matrix(root_vals[:, root_rot_cols[::-1]] * asf.angle_scale, "".join(root_rot_axes[::-1]))
    rotations[:, 0] = asf.root_axis @ motion @ asf.root_axis.T
    for k in range(1, j):
        bone = bone_of[k]
        if bone is None or not bone.dofs:
            continue
        vals = np.array([f[bone.name] for f in frames])
        rot_dofs = [d[1] for d in bone.dofs if d.startswith("r")]
        cols = [c for c, d in enumerate(bone.dofs) if d.startswith("r")]
        if len(cols) != len(bone.dofs):
            raise InputError(f"bone {bone.name!r} has translation dofs, which are not supported", asf.path, bone.line)
        m = euler_to_matrix(vals[:, cols[::-1]] * asf.angle_scale, "".join(rot_dofs[::-1]))
        rotations[:, k] = bone.axis @ m @ bone.axis.T
    return SourceMotion(
        joint_names=names,
        parents=np.array(parents),
        offsets=np.array(offsets) * asf.length_scale,
        rotations=rotations,
        root_translation=trans * asf.length_scale + asf.root_position,
        fps=fps,
        path=amc_path,
        kind="asf/amc",
        notes=[f"length scale {asf.length_scale:.6g} m per unit", f"{fps:g} fps (AMC stores none)"],
    )


def _parse_amc(path: Path, asf: AsfSkeleton) -> list[dict[str, list[float]]]:
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError as exc:
        raise InputError(f"cannot read AMC file: {exc}", path) from None
    expected = {name: len(b.dofs) for name, b in asf.bones.items() if b.dofs}
    expected["root"] = len(asf.root_order)
    frames: list[dict[str, list[float]]] = []
    current: dict[str, list[float]] | None = None
    frame_line = 0

    def close() -> None:
        if current is None:
            return
        missing = [n for n in expected if n not in current]
        if missing:
            raise InputError(f"frame {len(frames) + 1} lacks joint(s) {', '.join(missing)}", path, frame_line)
        frames.append(current)

    for i, raw in enumerate(lines):
        text = raw.strip()
        if not text or text.startswith("#") or text.startswith(":"):
            continue
        tokens = text.split()
        if len(tokens) == 1 and tokens[0].isdigit():
            close()
            if int(tokens[0]) != len(frames) + 1:
                raise InputError(f"frame number {tokens[0]} out of sequence (expected {len(frames) + 1})", path, i + 1)
            current, frame_line = {}, i + 1
            continue
        if current is None:
            raise InputError("joint values before the first frame number", path, i + 1)
        name = tokens[0]
        if name not in expected:
            raise InputError(f"joint {name!r} is not a bone with dofs in {asf.path.name}", path, i + 1)
        if len(tokens) - 1 != expected[name]:
            raise InputError(
                f"joint {name!r} has {len(tokens) - 1} values, the ASF declares {expected[name]}", path, i + 1
            )
        if name in current:
            raise InputError(f"joint {name!r} appears twice in frame {len(frames) + 1}", path, i + 1)
        try:
            values = [float(v) for v in tokens[1:]]
        except ValueError:
            raise InputError(f"joint {name!r} has a value that is not a number", path, i + 1) from None
        if not all(np.isfinite(values)):
            raise InputError(f"joint {name!r} has NaN or infinite values", path, i + 1)
        current[name] = values
    close()
    if not frames:
        raise InputError("no frames", path)
    return frames


def _floats(tokens: list[str], path: Path, line: int) -> np.ndarray:
    if len(tokens) != 3:
        raise InputError("expected 3 numbers", path, line)
    try:
        return np.array([float(t) for t in tokens])
    except ValueError:
        raise InputError("value is not a number", path, line) from None
