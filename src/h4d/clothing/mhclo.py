"""MakeHuman `.mhclo` proxies (clothes, hair, shoes, hats) and the `.obj` they name.

A proxy binds each garment vertex to a triangle of the hm08 base mesh (19,158 vertices):

    garment[i] = sum_k w[i, k] * base[idx[i, k]] + offset[i] * scale

`scale` is per axis: the distance along that axis between two reference base-mesh
vertices on the target mesh, divided by the distance stored in the file (MakeHuman 1.x's
convention). The ratio carries the unit change too: the files are in MakeHuman's
decimetres, so fitting to a body in metres gives metres. Axes are MakeHuman's: x to the
body's left, y up, z forward (the open-smpl canonical frame uses the same axes).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from h4d.errors import InputError

HM08_NUM_VERTICES = 19158
_AXES = {"x_scale": 0, "y_scale": 1, "z_scale": 2}


@dataclass(frozen=True)
class Proxy:
    """A parsed `.mhclo` proxy with its triangulated `.obj` mesh."""

    name: str
    path: Path
    obj_path: Path
    ref_vertices: np.ndarray  # (P, 3) int64 base-mesh vertex indices
    weights: np.ndarray  # (P, 3) float64 barycentric weights
    offsets: np.ndarray  # (P, 3) float64, base-mesh units, scaled per axis when fitted
    scale_refs: np.ndarray  # (3, 2) int64 reference vertex pair per axis x, y, z
    scale_dists: np.ndarray  # (3,) float64 their stored distance along that axis
    obj_vertices: np.ndarray  # (P, 3) float64 the garment as modelled on the default base mesh
    faces: np.ndarray  # (F, 3) int64 triangles (polygons fan-split)
    delete_verts: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  # (D,) hidden body vertices
    tags: tuple[str, ...] = ()
    z_depth: int = 0

    @property
    def num_vertices(self) -> int:
        return int(self.ref_vertices.shape[0])


def load_proxy(path: str | Path) -> Proxy:
    """Parse a `.mhclo` file and the `.obj` its `obj_file` line names (same folder)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as e:
        raise InputError(f"cannot read mhclo file: {e.strerror}", path) from None
    header: dict[str, tuple[int, list[str]]] = {}
    tags: list[str] = []
    rows: list[list[float]] = []
    row_lines: list[int] = []
    delete_tokens: list[tuple[str, int]] = []
    section = "header"
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        words = line.split()
        key = words[0]
        if _is_number(key):
            if section == "verts":
                if len(words) != 9:
                    raise InputError(
                        f"vertex line needs 9 values (3 indices, 3 weights, 3 offsets), got {len(words)}", path, lineno
                    )
                try:
                    rows.append([float(w) for w in words])
                except ValueError:
                    raise InputError(f"non-numeric value in vertex line: {line!r}", path, lineno) from None
                row_lines.append(lineno)
            elif section == "delete":
                delete_tokens.extend((w, lineno) for w in words)
            else:
                raise InputError(f"numbers outside a 'verts' or 'delete_verts' section: {line!r}", path, lineno)
            continue
        if key == "verts":
            section = "verts"
        elif key == "delete_verts":
            section = "delete"
            delete_tokens.extend((w, lineno) for w in words[1:])
        elif key == "tag":
            tags.append(" ".join(words[1:]))
        else:
            # header keywords may also follow the vertex block (several files put them there)
            section = "header" if section == "delete" else section
            header[key] = (lineno, words[1:])

    for key in ("obj_file", "x_scale", "y_scale", "z_scale"):
        if key not in header:
            raise InputError(f"missing '{key}' line", path)
    if not rows:
        raise InputError("no vertex lines after 'verts'", path)

    scale_refs = np.zeros((3, 2), np.int64)
    scale_dists = np.zeros(3, np.float64)
    for key, axis in _AXES.items():
        lineno, vals = header[key]
        try:
            if len(vals) != 3:
                raise ValueError
            a, b, d = int(vals[0]), int(vals[1]), float(vals[2])
        except ValueError:
            raise InputError(f"'{key}' needs 'vertex vertex distance', got {' '.join(vals)!r}", path, lineno) from None
        if not d > 0 or not np.isfinite(d):
            raise InputError(f"'{key}' distance must be positive, got {d}", path, lineno)
        for v in (a, b):
            if not 0 <= v < HM08_NUM_VERTICES:
                raise InputError(
                    f"'{key}' vertex {v} outside the hm08 base mesh (0..{HM08_NUM_VERTICES - 1})", path, lineno
                )
        scale_refs[axis] = (a, b)
        scale_dists[axis] = d

    table = np.asarray(rows, np.float64)
    if not np.isfinite(table).all():
        bad = row_lines[int(np.nonzero(~np.isfinite(table).all(1))[0][0])]
        raise InputError("NaN or infinite value in vertex line", path, bad)
    idx_f = table[:, :3]
    ref_vertices = idx_f.astype(np.int64)
    bad_rows = np.nonzero((idx_f != ref_vertices) | (ref_vertices < 0) | (ref_vertices >= HM08_NUM_VERTICES))[0]
    if bad_rows.size:
        raise InputError(
            f"vertex indices must be integers in 0..{HM08_NUM_VERTICES - 1}", path, row_lines[int(bad_rows[0])]
        )
    deleted_arr = np.asarray(sorted(set(_parse_ranges(delete_tokens, path))), np.int64)
    if deleted_arr.size and (deleted_arr.max() >= HM08_NUM_VERTICES):
        raise InputError(f"delete_verts index {int(deleted_arr.max())} outside the hm08 base mesh", path)

    obj_lineno, obj_words = header["obj_file"]
    if not obj_words:
        raise InputError("'obj_file' names no file", path, obj_lineno)
    obj_path = path.parent / " ".join(obj_words)
    obj_vertices, faces = load_obj(obj_path)
    if obj_vertices.shape[0] != table.shape[0]:
        raise InputError(
            f"{table.shape[0]} vertex lines but {obj_path.name} has {obj_vertices.shape[0]} vertices", path
        )
    z_depth = 0
    if "z_depth" in header:
        try:
            z_depth = int(header["z_depth"][1][0])
        except (ValueError, IndexError):
            raise InputError("'z_depth' needs an integer", path, header["z_depth"][0]) from None
    name = " ".join(header["name"][1]) if "name" in header else path.stem
    return Proxy(
        name=name,
        path=path,
        obj_path=obj_path,
        ref_vertices=ref_vertices,
        weights=table[:, 3:6].copy(),
        offsets=table[:, 6:9].copy(),
        scale_refs=scale_refs,
        scale_dists=scale_dists,
        obj_vertices=obj_vertices,
        faces=faces,
        delete_verts=deleted_arr,
        tags=tuple(tags),
        z_depth=z_depth,
    )


def load_obj(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (N, 3) float64 and triangles (F, 3) int64 of a Wavefront `.obj` (polygons fan-split)."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError as e:
        raise InputError(f"cannot read obj file: {e.strerror}", path) from None
    verts: list[tuple[float, float, float]] = []
    tris: list[tuple[int, int, int]] = []
    face_lines: list[int] = []
    for lineno, raw in enumerate(lines, start=1):
        words = raw.split("#", 1)[0].split()
        if not words:
            continue
        if words[0] == "v":
            try:
                if len(words) < 4:
                    raise ValueError
                verts.append((float(words[1]), float(words[2]), float(words[3])))
            except ValueError:
                raise InputError(f"vertex line needs 3 numbers: {raw.strip()!r}", path, lineno) from None
        elif words[0] == "f":
            try:
                corners = [int(w.split("/")[0]) for w in words[1:]]
            except ValueError:
                raise InputError(f"bad face line: {raw.strip()!r}", path, lineno) from None
            if len(corners) < 3:
                raise InputError(f"face needs at least 3 corners, got {len(corners)}", path, lineno)
            # obj indices are 1-based; negative ones count back from the last vertex read
            corners = [c - 1 if c > 0 else len(verts) + c for c in corners]
            for k in range(1, len(corners) - 1):
                tris.append((corners[0], corners[k], corners[k + 1]))
                face_lines.append(lineno)
    if not verts:
        raise InputError("obj file has no vertices", path)
    if not tris:
        raise InputError("obj file has no faces", path)
    v = np.asarray(verts, np.float64)
    f = np.asarray(tris, np.int64)
    if not np.isfinite(v).all():
        raise InputError("NaN or infinite vertex coordinate", path)
    bad = np.nonzero((f < 0).any(1) | (f >= len(v)).any(1))[0]
    if bad.size:
        raise InputError(f"face refers to a vertex outside 1..{len(v)}", path, face_lines[int(bad[0])])
    return v, f


def proxy_scale(proxy: Proxy, base_vertices: np.ndarray) -> np.ndarray:
    """(3,) per-axis offset scale on a target base mesh: |a - b| along each axis / stored distance."""
    a = base_vertices[proxy.scale_refs[:, 0], [0, 1, 2]]
    b = base_vertices[proxy.scale_refs[:, 1], [0, 1, 2]]
    return np.abs(a - b) / proxy.scale_dists


def fit_proxy(proxy: Proxy, base_vertices: np.ndarray) -> np.ndarray:
    """Garment vertices (P, 3) on a hm08-topology mesh `base_vertices` (19158, 3) in MakeHuman axes."""
    base_vertices = np.asarray(base_vertices, np.float64)
    if base_vertices.shape != (HM08_NUM_VERTICES, 3):
        raise InputError(f"base mesh must be ({HM08_NUM_VERTICES}, 3) hm08 vertices, got {base_vertices.shape}")
    if not np.isfinite(base_vertices).all():
        raise InputError("base mesh has NaN or infinite vertices")
    corners = base_vertices[proxy.ref_vertices]  # (P, 3 corners, 3 xyz)
    return np.einsum("pk,pkc->pc", proxy.weights, corners) + proxy.offsets * proxy_scale(proxy, base_vertices)


def _is_number(word: str) -> bool:
    try:
        float(word)
    except ValueError:
        return word == "-"
    return True


def _parse_ranges(tokens: list[tuple[str, int]], path: Path) -> list[int]:
    """`delete_verts` tokens (word, line): indices and 'a - b' inclusive ranges (which may span lines)."""
    out: list[int] = []
    pending_range = False
    lineno = tokens[-1][1] if tokens else None
    for w, lineno in tokens:
        if w == "-":
            if not out or pending_range:
                raise InputError("'-' in delete_verts without a start index", path, lineno)
            pending_range = True
            continue
        try:
            v = int(w)
        except ValueError:
            raise InputError(f"delete_verts index {w!r} is not an integer", path, lineno) from None
        if v < 0:
            raise InputError(f"negative delete_verts index {v}", path, lineno)
        if pending_range:
            if v < out[-1]:
                raise InputError(f"delete_verts range {out[-1]} - {v} runs backwards", path, lineno)
            out.extend(range(out[-1] + 1, v + 1))
            pending_range = False
        else:
            out.append(v)
    if pending_range:
        raise InputError("delete_verts range without an end index", path, lineno)
    return out
