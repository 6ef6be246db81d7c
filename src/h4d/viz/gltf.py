"""A mesh sequence as one animated glTF 2.0 binary (.glb), with morph targets.

    write_glb_sequence(path, vertices (T, V, 3), faces (F, 3), fps=30)

Frame 0 is the base mesh; frame t > 0 is morph target t - 1 (its vertex offsets from frame 0),
and the animation switches the weights one-hot per frame (STEP interpolation), so every
frame's vertices are exact (float32): the clothing offsets and pose blend shapes that a
skinned armature could not reproduce are kept. Blender, three.js and gltf viewers play it.
"""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np

from h4d.errors import InputError
from h4d.io import write_bytes_atomic
from h4d.viz.mesh_check import check_mesh_arrays

FLOAT, UINT16, UINT32 = 5126, 5123, 5125
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963


class GlbBuffer:
    """The binary chunk of a .glb being built: each `add` appends an array (4-byte aligned)
    with its bufferView and accessor and returns the accessor's index."""

    def __init__(self):
        self.blobs, self.views, self.accessors = [], [], []

    def add(self, array: np.ndarray, component: int, kind: str, target: int | None = None, bounds: bool = False) -> int:
        array = np.ascontiguousarray(array)
        data = array.tobytes()
        offset = sum(len(b) for b in self.blobs)
        self.blobs.append(data + b"\x00" * (-len(data) % 4))
        view = {"buffer": 0, "byteOffset": offset, "byteLength": len(data)}
        if target is not None:
            view["target"] = target
        self.views.append(view)
        accessor = {
            "bufferView": len(self.views) - 1,
            "componentType": component,
            "count": int(array.shape[0]),
            "type": kind,
        }
        if bounds:
            flat = array.reshape(array.shape[0], -1)
            accessor["min"], accessor["max"] = flat.min(0).astype(float).tolist(), flat.max(0).astype(float).tolist()
        self.accessors.append(accessor)
        return len(self.accessors) - 1


def write_glb(path: str | Path, gltf: dict, buffer: GlbBuffer) -> Path:
    """The glTF JSON and its buffer as one .glb file, written atomically."""
    binary = b"".join(buffer.blobs)
    gltf = {
        **gltf,
        "buffers": [{"byteLength": len(binary)}],
        "bufferViews": buffer.views,
        "accessors": buffer.accessors,
    }
    text = json.dumps(gltf, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(binary), 0x004E4942) + binary
    path = Path(path)
    write_bytes_atomic(path, struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body)
    return path


def write_glb_sequence(path: str | Path, vertices: np.ndarray, faces: np.ndarray, fps: float = 30.0) -> Path:
    vertices = np.asarray(vertices, np.float32)
    faces = np.asarray(faces)
    if vertices.ndim != 3 or len(vertices) == 0:
        raise InputError(f"a sequence is (T, V, 3) vertices, got {vertices.shape}", path)
    check_mesh_arrays(vertices, faces, path)
    if not (np.isfinite(fps) and fps > 0):
        raise InputError(f"the frame rate must be positive, got {fps}")
    frames = len(vertices)
    buf = GlbBuffer()
    base = buf.add(vertices[0], FLOAT, "VEC3", ARRAY_BUFFER, bounds=True)
    indices = buf.add(faces.astype(np.uint32).reshape(-1), UINT32, "SCALAR", ELEMENT_ARRAY_BUFFER)
    targets = [
        {"POSITION": buf.add(vertices[t] - vertices[0], FLOAT, "VEC3", ARRAY_BUFFER, bounds=True)}
        for t in range(1, frames)
    ]
    primitive = {"attributes": {"POSITION": base}, "indices": indices, "mode": 4}
    mesh = {"primitives": [primitive], "name": "h4d sequence"}
    gltf = {
        "asset": {"version": "2.0", "generator": "h4d"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": "h4d"}],
        "meshes": [mesh],
    }
    if targets:
        primitive["targets"] = targets
        mesh["weights"] = [0.0] * len(targets)
        times = buf.add((np.arange(frames, dtype=np.float32) / fps), FLOAT, "SCALAR")
        buf.accessors[times]["min"], buf.accessors[times]["max"] = [0.0], [float((frames - 1) / fps)]
        weights = np.zeros((frames, len(targets)), np.float32)
        weights[np.arange(1, frames), np.arange(frames - 1)] = 1.0  # frame t shows target t - 1
        output = buf.add(weights.reshape(-1), FLOAT, "SCALAR")
        gltf["animations"] = [
            {
                "name": "sequence",
                "samplers": [{"input": times, "output": output, "interpolation": "STEP"}],
                "channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}],
            }
        ]
    return write_glb(path, gltf, buf)


def read_glb_sequence(path: str | Path) -> tuple[np.ndarray, np.ndarray, float]:
    """The inverse of write_glb_sequence (for checks): (T, V, 3) vertices, faces, fps."""
    data = Path(path).read_bytes()
    magic, version, length = struct.unpack_from("<4sII", data, 0)
    if magic != b"glTF" or version != 2 or length != len(data):
        raise InputError("not a glTF 2.0 binary", path)
    json_length, _ = struct.unpack_from("<II", data, 12)
    gltf = json.loads(data[20 : 20 + json_length])
    bin_start = 20 + json_length + 8
    binary = data[bin_start:]

    def read(index: int) -> np.ndarray:
        acc = gltf["accessors"][index]
        view = gltf["bufferViews"][acc["bufferView"]]
        dtype = np.float32 if acc["componentType"] == FLOAT else np.uint32
        width = {"SCALAR": 1, "VEC3": 3}[acc["type"]]
        raw = np.frombuffer(binary, dtype, acc["count"] * width, view["byteOffset"])
        return raw.reshape(acc["count"], width) if width > 1 else raw

    primitive = gltf["meshes"][0]["primitives"][0]
    base = read(primitive["attributes"]["POSITION"])
    faces = read(primitive["indices"]).reshape(-1, 3)
    frames = [base] + [base + read(t["POSITION"]) for t in primitive.get("targets", [])]
    fps = 30.0
    if "animations" in gltf:
        times = read(gltf["animations"][0]["samplers"][0]["input"])
        fps = 1.0 / float(times[1] - times[0]) if len(times) > 1 else fps
    return np.stack(frames), faces, fps
