"""A user's sequence on disk: one file per frame in a folder, read into point clouds.

    frames, names = load_frames("scan_folder/", points_per_mesh=8192)

Files are taken in natural order of their names (frame2 before frame10). Formats:
- `.npy`: an (N, 3) array of points;
- `.npz`: a `points` (N, 3) array, or `vertices` (V, 3) with optional `faces` (F, 3);
- `.ply`, `.obj`, `.off`, `.stl`, `.glb`: through trimesh; a file with faces is a mesh.
Meshes are sampled area-weighted (`points_per_mesh`, seeded per frame); point clouds are
used as they are, so frames may hold different numbers of points. Units are metres, Y up.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np

from h4d.errors import InputError

POINT_FILES = (".npy", ".npz", ".ply", ".obj", ".off", ".stl", ".glb")


def _natural_key(path: Path) -> list:
    return [int(part) if part.isdigit() else part.lower() for part in re.split(r"(\d+)", path.name)]


def frame_files(folder: str | Path) -> list[Path]:
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError("not a folder of per-frame files", folder)
    files = sorted((p for p in folder.iterdir() if p.suffix.lower() in POINT_FILES and p.is_file()), key=_natural_key)
    if not files:
        raise InputError(f"no frame files ({', '.join(POINT_FILES)}) in the folder", folder)
    return files


def load_frame(path: str | Path, points_per_mesh: int = 8192, seed: int = 0) -> np.ndarray:
    """One file -> (N, 3) float32 points (a mesh's surface sampled, a cloud as it is)."""
    path = Path(path)
    vertices, faces = _read(path)
    raw = np.asarray(vertices)
    if not (np.issubdtype(raw.dtype, np.number) or raw.dtype == bool):
        raise InputError(f"points must be numbers, got an array of {raw.dtype}", path)
    vertices = np.asarray(vertices, dtype=np.float64)
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise InputError(f"points must be (N, 3), got {vertices.shape}", path)
    if len(vertices) == 0:
        raise InputError("the frame has no points", path)
    if not np.isfinite(vertices).all():
        from h4d.data.plausibility import person_problem

        hint = ""
        if raw.dtype == np.float32 and raw.ndim == 2 and "byte order" in (person_problem(raw) or ""):
            hint = "; with the bytes of each float swapped it is a person: floats read with the wrong byte order"
        raise InputError("the frame's points contain NaN or infinite values" + hint, path)
    if faces is not None and len(faces):
        faces = np.asarray(faces)
        if faces.ndim != 2 or faces.shape[1] != 3 or faces.min() < 0 or faces.max() >= len(vertices):
            raise InputError(f"faces must be (F, 3) indices below {len(vertices)}", path)
        import torch

        from h4d.geometry.sampling import sample_surface

        generator = torch.Generator().manual_seed(seed)
        try:
            points = sample_surface(
                torch.as_tensor(vertices)[None], torch.as_tensor(faces).long(), points_per_mesh, generator
            )[0]
        except InputError as exc:
            raise InputError(f"cannot sample the mesh: {exc}", path) from None
        return points.numpy().astype(np.float32)
    return vertices.astype(np.float32)


def _read(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    suffix = path.suffix.lower()
    try:
        if suffix == ".npy":
            from h4d.io import load_npy

            return load_npy(path, "frame file"), None
        if suffix == ".npz":
            from h4d.io import load_npz

            arrays = load_npz(path, "frame file")
            if "points" in arrays:
                return arrays["points"], None
            if "vertices" in arrays:
                return arrays["vertices"], arrays.get("faces")
            raise InputError(f"a frame .npz needs 'points' or 'vertices' (has {sorted(arrays)})", path)
        import trimesh

        loaded = trimesh.load(path, process=False)
        if isinstance(loaded, trimesh.Scene):
            loaded = loaded.to_geometry() if hasattr(loaded, "to_geometry") else loaded.dump(concatenate=True)
        faces = getattr(loaded, "faces", None)
        return np.asarray(loaded.vertices), (None if faces is None or len(faces) == 0 else np.asarray(faces))
    except InputError:
        raise
    except Exception as exc:  # a truncated or corrupt file: name it, whatever the reader raised
        raise InputError(f"cannot read the frame ({type(exc).__name__}: {exc})", path) from None


def load_frames(folder: str | Path, points_per_mesh: int = 8192, seed: int = 0) -> tuple[list[np.ndarray], list[str]]:
    """Every frame file of `folder` -> (points per frame, file names)."""
    files = frame_files(folder)
    from tqdm import tqdm

    bar = tqdm(files, desc="reading frames", unit="file", disable=len(files) < 30, leave=False)
    return [load_frame(p, points_per_mesh, seed + i) for i, p in enumerate(bar)], [p.name for p in files]


DEPTH_FILES = (".npy", ".npz")


def load_depth_frames(folder: str | Path, missing_ok: bool = False, with_viewpoints: bool = False):
    """A folder of depth images and their cameras -> back-projected points per frame.

    Depth: one `.npy` (H, W) array per frame (or `.npz` with a `depth` array), metres along
    the camera's viewing axis, 0 or NaN where nothing was measured. Cameras: `cameras.json`,
    a list with one camera per frame or a single camera for all, each
    {"position": [x, y, z], "target": [x, y, z] (or "rotation": 3x3 camera-to-world, the camera
    looking along its -z), "fov_deg": vertical field of view, "width": W, "height": H}.
    `missing_ok`: an image with no valid pixel is None (a missing frame) instead of an error.
    Returns the frames (list of (N, 3) or None) and the file names, and with `with_viewpoints`
    each frame's camera position (T, 1, 3) too."""
    import json

    from h4d.geometry.depth import Camera, back_project

    folder = Path(folder)
    camera_file = folder / "cameras.json"
    if not camera_file.is_file():
        raise InputError("a depth folder needs cameras.json (one camera per frame, or one for all)", folder)
    try:
        spec = json.loads(camera_file.read_text())
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot read the cameras ({exc})", camera_file) from None
    files = [p for p in frame_files(folder) if p.suffix.lower() in DEPTH_FILES]
    if not files:
        raise InputError("no depth images (.npy / .npz) in the folder", folder)
    specs = spec if isinstance(spec, list) else [spec] * len(files)
    if len(specs) != len(files):
        raise InputError(f"{len(specs)} cameras for {len(files)} depth images", camera_file)
    frames, positions = [], []
    for path, camera_spec in zip(files, specs):
        if path.suffix.lower() == ".npy":
            from h4d.io import load_npy

            depth = load_npy(path, "depth image")
        else:
            from h4d.io import load_npz

            depth = load_npz(path, "depth image", ("depth",))["depth"]
        try:
            camera = Camera.from_dict(camera_spec)
        except InputError as exc:
            raise InputError(str(exc), camera_file) from None
        positions.append(camera.position)
        if depth.ndim != 2:
            raise InputError(f"a depth image must be (H, W), got {depth.shape}", path)
        try:
            points = back_project(depth, camera)
        except InputError as exc:
            raise InputError(str(exc), path) from None
        if len(points) == 0:
            if not missing_ok:
                raise InputError("the depth image has no valid pixel", path)
            frames.append(None)
            continue
        frames.append(points.astype(np.float32))
    if all(f is None for f in frames):
        raise InputError("no depth image has a valid pixel", folder)
    if with_viewpoints:
        return frames, [p.name for p in files], np.stack(positions)[:, None]
    return frames, [p.name for p in files]


def load_capture_frames(
    folder: str | Path,
    config=None,
    progress: bool = True,
    background=None,
    missing_ok: bool = False,
    with_viewpoints: bool = False,
):
    """A capture folder (`h4d.data.captures`: several depth cameras, 16-bit PNGs) -> the
    person's world points per frame, the frame names and the Segmentation that found them
    (floor, walls and furniture removed, flying pixels dropped; `config`: SegmentConfig).
    `background`: a capture folder of the same scene without the person (all its frames'
    points are removed first). `missing_ok`: a frame where no person is found is None (a
    missing frame, named in a warning) instead of an error, unless it is every frame.
    `with_viewpoints`: every camera's position per frame (T, C, 3) as a fourth value."""
    from h4d.data.captures import capture_points, read_capture
    from h4d.geometry.segment import segment_person

    capture = read_capture(folder, progress=progress)
    points, _ = capture_points(capture, progress=progress)
    room = None
    if background is not None:
        empty = read_capture(background)
        picks = np.unique(np.linspace(0, empty.depth.shape[1] - 1, min(5, empty.depth.shape[1])).round().astype(int))
        empty.depth = empty.depth[:, picks]  # a few frames: the room does not move
        room = np.concatenate(capture_points(empty)[0])
        if len(room) < 3:
            raise InputError("the background capture holds no measured points", background)
    # moving cameras: what a camera turned away from is not motion
    segmentation = segment_person(points, config, background=room, progress=progress, views=capture.views())
    frames: list[np.ndarray | None] = [p[m].astype(np.float32) for p, m in zip(points, segmentation.masks)]
    empty = segmentation.stats["empty_frames"]
    if empty and missing_ok and len(empty) < len(frames):
        print(f"h4d: warning: no person found in frames {empty} of the capture; completed", file=sys.stderr)
        frames = [None if t in set(empty) else f for t, f in enumerate(frames)]
    elif empty:
        raise InputError(
            f"no person found in frames {segmentation.stats['empty_frames']} of the capture (is someone in view? "
            "--bbox limits the search to a box, --background removes an empty-room recording first)",
            folder,
        )
    names = [f"frame_{t:06d}" for t in range(len(frames))]
    if with_viewpoints:
        return frames, names, segmentation, capture.viewpoints()
    return frames, names, segmentation
