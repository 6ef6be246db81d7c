"""Depth recordings of a moving person, as sensors give them, and reading them back.

    cameras = capture_cameras(world_vertices, CaptureConfig(views=4), rng)
    room = make_room(world_vertices, rng, [c.position for c in cameras])  # floor, walls, furniture: (V, 3), (F, 3)
    depth, person = render_capture_frame(vertices_t, faces, room, camera, config, rng)
    write_capture(folder, depths, masks, cameras, fps=30, source={...})
    capture = read_capture(folder)                              # Capture: depth (C, T, H, W) m, cameras
    frames, pixels = capture_points(capture)                    # per frame the world points of every camera

The layout is what a user's recording looks like once exported from the sensor SDK:

    CAPTURE/cameras.json      {"format": "h4d-capture", "version": 1, "fps": 30, "frames": T,
                               "depth_unit_m": 0.001, "cameras": [{"name", "position", "rotation"
                               (3x3 camera-to-world, looking along -z), "fov_deg" (vertical),
                               "width", "height", and for a moving camera (version 2)
                               "path": [{"position", "rotation"} per frame]}, ...]}
    CAPTURE/depth/<camera>/<frame>.png   16-bit depth in millimetres, 0 = no measurement
    CAPTURE/mask/<camera>/<frame>.png    8-bit, 255 where the pixel sees the person (rendered
                                         captures only: the ground truth of the segmentation)

Rendering (`h4d data captures`) puts a stored window's clothed person into a room (a floor
at the person's lowest point, walls, boxes away from the person's path and out of every
camera's view of the person), sees it with 1-4 depth cameras (Kinect v2 512 x 424 or Azure
Kinect NFOV 640 x 576 intrinsics, mounted 0.8-2 m high at 2.2-3.2 m; nothing measured
outside the sensor's range: 0.5-4.5 m, 0.5-3.86 m), then adds what sensors add: axial noise
growing with the square of the depth (1.2 mm + 1.9 mm (z - 0.4 m)^2, the Kinect model of
Nguyen et al. 2012, at most 17 mm), flying pixels at silhouette edges (a depth between the
foreground and the background), dropped pixels, and millimetre quantisation. `handheld`
cameras move: an operator stepping sideways along an arc (up to 0.5 m over the window), the
gait's vertical bob, hand tremor and aim jitter, every frame's pose in `cameras.json`.
Seeded: the same window and seed give the same recording.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from h4d.errors import InputError
from h4d.geometry.depth import Camera, back_project, render_depth_faces

FORMAT = "h4d-capture"
VERSION = 2  # 2: a camera may carry a per-frame "path" (a moving camera); 1 (static cameras) still reads
READS = (1, 2)
DEPTH_UNIT_M = 0.001
# name -> (width, height, vertical field of view in degrees, nearest and furthest depth in metres)
SENSORS = {"kinect-v2": (512, 424, 60.0, 0.5, 4.5), "azure-nfov": (640, 576, 65.0, 0.5, 3.86)}
MAX_NOISE_M = 0.017  # the random error the time-of-flight sensors' specifications allow at the far end


@dataclass
class CaptureConfig:
    views: int = 4
    sensor: str = "azure-nfov"
    room: bool = True  # floor, walls and furniture; False = the person alone (the clean case)
    noise: bool = True
    flying_pixels: float = 0.5  # share of the silhouette-edge pixels that become a blend
    dropout: float = 0.01  # share of pixels with no measurement
    size_scale: float = 1.0  # image size factor (0.5 halves both sides: faster tests)
    handheld: bool = False  # the cameras move (an operator walking with them), not mounted

    def __post_init__(self) -> None:
        if not 1 <= self.views <= 8:
            raise InputError(f"a capture has 1 to 8 cameras, got {self.views}")
        if self.sensor not in SENSORS:
            raise InputError(f"unknown sensor '{self.sensor}' (known: {', '.join(SENSORS)})")
        if not 0 <= self.flying_pixels <= 1 or not 0 <= self.dropout < 0.5 or not 0.05 <= self.size_scale <= 2:
            raise InputError("flying_pixels must be in [0, 1], dropout in [0, 0.5), size_scale in [0.05, 2]")


@dataclass
class Capture:
    depth: np.ndarray  # (C, T, H, W) metres, 0 = no measurement
    cameras: list[Camera]
    fps: float
    names: list[str]
    mask: np.ndarray | None = None  # (C, T, H, W) bool person pixels, when the capture has them
    meta: dict | None = None
    paths: list[list[Camera]] | None = None  # per camera, its pose in every frame (moving cameras)

    def camera(self, c: int, t: int) -> Camera:
        """Camera c as it was in frame t."""
        return self.cameras[c] if self.paths is None else self.paths[c][t]

    def viewpoints(self) -> np.ndarray:
        """(T, C, 3) every camera's world position in every frame."""
        frames = self.depth.shape[1]
        return np.array([[self.camera(c, t).position for c in range(len(self.cameras))] for t in range(frames)])

    def views(self) -> list[list[Camera]] | None:
        """Per frame every camera's pose (for h4d.geometry.segment), None when they are mounted."""
        if self.paths is None:
            return None
        return [[self.camera(c, t) for c in range(len(self.cameras))] for t in range(self.depth.shape[1])]


def _box(low, high) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    box = trimesh.creation.box(bounds=np.array([low, high], np.float64))
    return np.asarray(box.vertices), np.asarray(box.faces)


# how far a handheld camera may leave its start (`handheld_paths`: at most 0.5 m of arc, bob, tremor)
CAMERA_CLEARANCE_M = 0.6


def sight_distance(
    points: np.ndarray, cameras: np.ndarray, path: np.ndarray, body_radius: float, camera_radius: float
) -> np.ndarray:
    """points (K, 2) on the floor -> (K,) how far each lies outside every camera's view of the
    person, in metres (negative: inside it). A camera at (C, 2) `cameras` sees the body of
    each frame (centre (T, 2) `path`, radius `body_radius`) through a corridor that widens from
    `camera_radius` at the camera (where it may stand) to the body's radius at the body."""
    u = np.linspace(0.0, 1.0, 21)[:, None, None, None]  # (U, 1, 1, 1) along the sight line
    start, end = cameras[None, :, None], path[None, None]  # (1, C, 1, 2), (1, 1, T, 2)
    line = start + u * (end - start)  # (U, C, T, 2)
    width = camera_radius * (1 - u[..., 0]) + body_radius * u[..., 0]  # (U, 1, 1)
    gap = np.linalg.norm(points[:, None, None, None] - line[None], axis=-1) - width[None]  # (K, U, C, T)
    return gap.reshape(len(points), -1).min(1)


def make_room(
    world_vertices: np.ndarray, rng: np.random.Generator, cameras: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """A room around the person of (T, V, 3) world meshes (Y up): a floor at their lowest
    point, three walls 3.8-4.5 m from the path's centre, up to 3 boxes at least 1.2 m from the path
    and, with the (C, 3) world `cameras` given, none between a camera (or where a handheld one
    may walk) and the person: people set up a depth camera where it sees the person, so the
    furniture is background, never an occluder (`sight_distance`)."""
    low = world_vertices.reshape(-1, 3).min(0)
    path = world_vertices.mean(1)[:, [0, 2]]  # (T, 2) the body's centre over the floor
    flat = world_vertices[..., [0, 2]] - path[:, None]
    body_radius = float(np.linalg.norm(flat, axis=-1).max())  # the widest the person reaches over the floor
    seen_from = None if cameras is None else np.asarray(cameras, np.float64).reshape(-1, 3)[:, [0, 2]]
    centre = path.mean(0)
    floor_y = float(low[1])
    parts = [_box((centre[0] - 6, floor_y - 0.1, centre[1] - 6), (centre[0] + 6, floor_y, centre[1] + 6))]
    height = floor_y + rng.uniform(2.5, 3.0)
    for side in rng.permutation(4)[:3]:
        d = rng.uniform(3.8, 4.5)
        if side == 0:
            parts.append(_box((centre[0] - 6, floor_y, centre[1] - d - 0.1), (centre[0] + 6, height, centre[1] - d)))
        elif side == 1:
            parts.append(_box((centre[0] - 6, floor_y, centre[1] + d), (centre[0] + 6, height, centre[1] + d + 0.1)))
        elif side == 2:
            parts.append(_box((centre[0] - d - 0.1, floor_y, centre[1] - 6), (centre[0] - d, height, centre[1] + 6)))
        else:
            parts.append(_box((centre[0] + d, floor_y, centre[1] - 6), (centre[0] + d + 0.1, height, centre[1] + 6)))
    placed = 0
    for _ in range(200):
        if placed == 3:
            break
        size = rng.uniform([0.3, 0.4, 0.3], [1.0, 1.1, 0.8])
        angle, radius = rng.uniform(0, 2 * np.pi), rng.uniform(1.6, 3.2)
        xz = centre + radius * np.array([np.cos(angle), np.sin(angle)])
        half = 0.5 * np.linalg.norm(size[[0, 2]])  # the box's footprint, as a disc
        if np.linalg.norm(path - xz, axis=1).min() < 1.2 + half:
            continue
        if cameras is not None and sight_distance(xz[None], seen_from, path, body_radius, CAMERA_CLEARANCE_M)[0] < half:
            continue
        parts.append(
            _box(
                (xz[0] - size[0] / 2, floor_y, xz[1] - size[2] / 2),
                (xz[0] + size[0] / 2, floor_y + size[1], xz[1] + size[2] / 2),
            )
        )
        placed += 1
    vertices, faces, offset = [], [], 0
    for v, f in parts:
        vertices.append(v)
        faces.append(f + offset)
        offset += len(v)
    return np.concatenate(vertices), np.concatenate(faces)


def capture_cameras(world_vertices: np.ndarray, config: CaptureConfig, rng: np.random.Generator) -> list[Camera]:
    """`config.views` cameras around the person's path, evenly spaced in azimuth (a random
    start), 2.2-3.2 m from its centre, 0.8-2.0 m above the floor, aimed at the body's middle."""
    width, height, fov = SENSORS[config.sensor][:3]
    width, height = (max(8, int(round(s * config.size_scale))) for s in (width, height))
    low, high = world_vertices.reshape(-1, 3).min(0), world_vertices.reshape(-1, 3).max(0)
    centre = world_vertices.mean(1).mean(0)
    target = np.array([centre[0], low[1] + 0.5 * (high[1] - low[1]), centre[2]])
    start = rng.uniform(0, 2 * np.pi)
    cameras = []
    for k in range(config.views):
        angle = start + 2 * np.pi * k / config.views
        distance = rng.uniform(2.2, 3.2)
        position = np.array(
            [centre[0] + distance * np.sin(angle), low[1] + rng.uniform(0.8, 2.0), centre[2] + distance * np.cos(angle)]
        )
        cameras.append(Camera.look_at(position, target, fov_deg=fov, width=width, height=height))
    return cameras


def handheld_paths(
    cameras: list[Camera], target: np.ndarray, frames: int, rng: np.random.Generator, fps: float = 30.0
) -> list[list[Camera]]:
    """Each camera carried by someone walking with it: a sideways step along the arc about the
    target (0.2-0.5 m over the window, either way), the gait's bob (1.5-2 Hz, 1-2 cm), hand
    tremor (a smoothed random walk, ~3 mm) and aim jitter (~1 degree): every frame's pose."""
    time = np.arange(frames) / fps
    paths = []
    for camera in cameras:
        offset = camera.position - target
        radius, height = np.hypot(offset[0], offset[2]), offset[1]
        start = np.arctan2(offset[0], offset[2])
        sweep = rng.uniform(0.2, 0.5) * rng.choice([-1.0, 1.0]) / radius  # radians over the window
        angle = start + sweep * np.linspace(0.0, 1.0, frames)
        bob = rng.uniform(0.01, 0.02) * np.sin(2 * np.pi * rng.uniform(1.5, 2.0) * time + rng.uniform(0, 2 * np.pi))
        tremor = np.cumsum(rng.normal(0.0, 0.0015, (frames, 3)), axis=0)
        tremor -= np.linspace(0.0, 1.0, frames)[:, None] * tremor[-1]  # a wander, not a drift
        aim = np.cumsum(rng.normal(0.0, 0.004, (frames, 3)), axis=0)  # ~1 degree at 2.5 m
        path = []
        for t in range(frames):
            position = target + [radius * np.sin(angle[t]), height + bob[t], radius * np.cos(angle[t])] + tremor[t]
            path.append(
                Camera.look_at(
                    position, target + aim[t], fov_deg=camera.fov_deg, width=camera.width, height=camera.height
                )
            )
        paths.append(path)
    return paths


def render_capture_frame(
    person_vertices: np.ndarray,
    person_faces: np.ndarray,
    room: tuple[np.ndarray, np.ndarray] | None,
    camera: Camera,
    config: CaptureConfig,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """One camera's view of one frame: (H, W) depth in metres as the sensor reports it
    (noise, flying pixels, drop-outs, 1 mm steps) and (H, W) bool: the pixel measures the person."""
    if room is not None:
        vertices = np.concatenate([person_vertices, room[0]])
        faces = np.concatenate([person_faces, room[1] + len(person_vertices)])
    else:
        vertices, faces = person_vertices, person_faces
    depth, face = render_depth_faces(vertices, faces, camera)
    near, far_range = SENSORS[config.sensor][3:]
    depth = np.where((depth >= near) & (depth <= far_range), depth, 0.0)  # outside the sensor's range
    person = (face >= 0) & (face < len(person_faces)) & (depth > 0)
    hit = depth > 0
    if config.noise:
        sigma = np.minimum(0.0012 + 0.0019 * np.square(np.maximum(depth - 0.4, 0.0)), MAX_NOISE_M)
        depth = np.where(hit, depth + rng.normal(0.0, 1.0, depth.shape) * sigma, 0.0)
    if config.flying_pixels > 0:
        # a pixel whose 4-neighbour is 10 cm further sits on a silhouette edge: with this
        # probability it reports a blend of the two depths (the sensor's mixed pixel)
        far = np.zeros_like(depth)
        for axis in (0, 1):
            for step in (-1, 1):
                neighbour = np.roll(depth, step, axis=axis)
                far = np.maximum(far, np.where(neighbour > 0, neighbour, depth + 1.0))
        edge = hit & (far - depth > 0.1)
        flying = edge & (rng.random(depth.shape) < config.flying_pixels)
        alpha = rng.uniform(0.2, 0.8, depth.shape)
        depth = np.where(flying, (1 - alpha) * depth + alpha * np.minimum(far, depth + 3.0), depth)
        depth = np.where(depth <= far_range, depth, 0.0)
        person &= ~flying
    if config.dropout > 0:
        dropped = rng.random(depth.shape) < config.dropout
        depth = np.where(dropped, 0.0, depth)
        person &= ~dropped
    depth = np.round(np.clip(depth, 0.0, 65.535) / DEPTH_UNIT_M) * DEPTH_UNIT_M
    person &= depth > 0
    return depth, person


def _camera_names(count: int) -> list[str]:
    return [f"cam{k}" for k in range(count)]


def write_capture(
    folder: str | Path,
    depth: np.ndarray,
    cameras: list[Camera],
    fps: float,
    mask: np.ndarray | None = None,
    source: dict | None = None,
    paths: list[list[Camera]] | None = None,
) -> Path:
    """Write (C, T, H, W) depth (metres) and optional person masks in the capture layout,
    into a staging folder renamed into place (an existing capture is replaced whole; a folder
    that is not a capture is refused). `paths`: per camera its pose in every frame (moving
    cameras; `cameras` then give the intrinsics and frame 0)."""
    import os
    import shutil

    from PIL import Image

    folder = Path(folder)
    depth = np.asarray(depth)
    if depth.ndim != 4 or depth.shape[0] != len(cameras):
        raise InputError(f"depth must be (cameras, frames, H, W) with {len(cameras)} cameras, got {depth.shape}")
    if folder.exists() and not (folder / "cameras.json").is_file():
        raise InputError("exists and is not a capture folder (no cameras.json): refusing to replace it", folder)
    if paths is not None and (len(paths) != len(cameras) or any(len(p) != depth.shape[1] for p in paths)):
        raise InputError(f"paths must hold {len(cameras)} cameras x {depth.shape[1]} frames")
    names = _camera_names(len(cameras))
    staging = folder.with_name(f".{folder.name}.writing-{os.getpid()}")
    if staging.exists():
        shutil.rmtree(staging)
    for c, name in enumerate(names):
        (staging / "depth" / name).mkdir(parents=True)
        if mask is not None:
            (staging / "mask" / name).mkdir(parents=True)
        for t in range(depth.shape[1]):
            millimetres = np.round(depth[c, t] / DEPTH_UNIT_M).astype(np.uint16)
            Image.fromarray(millimetres).save(staging / "depth" / name / f"{t:06d}.png")
            if mask is not None:
                Image.fromarray(np.where(mask[c, t], 255, 0).astype(np.uint8)).save(
                    staging / "mask" / name / f"{t:06d}.png"
                )
    meta = {
        "format": FORMAT,
        "version": VERSION,
        "fps": float(fps),
        "frames": int(depth.shape[1]),
        "depth_unit_m": DEPTH_UNIT_M,
        "cameras": [{"name": n, **cam.to_dict()} for n, cam in zip(names, cameras)],
        "source": source or {},
    }
    if paths is not None:
        for spec, path in zip(meta["cameras"], paths):
            spec["path"] = [{"position": p.position.tolist(), "rotation": p.rotation.tolist()} for p in path]
    else:
        meta["version"] = 1  # static cameras: what every h4d that reads captures reads
    (staging / "cameras.json").write_text(json.dumps(meta, indent=1))
    if folder.exists():
        old = folder.with_name(f".{folder.name}.old-{os.getpid()}")
        os.replace(folder, old)
        os.replace(staging, folder)
        shutil.rmtree(old)
    else:
        folder.parent.mkdir(parents=True, exist_ok=True)
        os.replace(staging, folder)
    return folder


def is_capture(folder: str | Path) -> bool:
    """True when `folder/cameras.json` describes a multi-camera capture (this layout)."""
    path = Path(folder) / "cameras.json"
    if not path.is_file():
        return False
    try:
        meta = json.loads(path.read_text())
    except (OSError, ValueError):
        return False
    return isinstance(meta, dict) and meta.get("format") == FORMAT


def read_capture(folder: str | Path, progress: bool = False) -> Capture:
    """A capture folder -> Capture (every camera's depth, in metres). Each missing, unreadable
    or mis-sized image is an error naming the file."""
    from PIL import Image, UnidentifiedImageError
    from tqdm import tqdm

    folder = Path(folder)
    path = folder / "cameras.json"
    try:
        meta = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError("not a capture: no cameras.json", folder) from None
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot read the cameras ({exc})", path) from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise InputError(
            f"not an {FORMAT} file (format {meta.get('format') if isinstance(meta, dict) else None})", path
        )
    if meta.get("version") not in READS:
        raise InputError(
            f"capture version {meta.get('version')}; this h4d reads versions {', '.join(map(str, READS))}", path
        )
    try:
        unit = float(meta.get("depth_unit_m", DEPTH_UNIT_M))
        fps = float(meta["fps"])
        frames = int(meta["frames"])
        specs = list(meta["cameras"])
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"cameras.json needs fps, frames and cameras ({exc})", path) from None
    if not (np.isfinite(unit) and unit > 0 and np.isfinite(fps) and fps > 0 and frames >= 1 and specs):
        raise InputError(f"cameras.json: depth_unit_m {unit}, fps {fps}, frames {frames}, {len(specs)} cameras", path)
    cameras, names, paths = [], [], []
    for spec in specs:
        try:
            cameras.append(Camera.from_dict(spec))
            names.append(str(spec["name"]))
            paths.append(_camera_path(spec, cameras[-1], frames))
        except (InputError, KeyError, TypeError) as exc:
            raise InputError(f"camera {len(cameras)}: {exc}", path) from None

    def load(kind: str, c: int, t: int, dtype) -> np.ndarray:
        image_path = folder / kind / names[c] / f"{t:06d}.png"
        try:
            with Image.open(image_path) as image:
                array = np.asarray(image)
        except FileNotFoundError:
            raise InputError(f"missing {kind} image (cameras.json says {frames} frames)", image_path) from None
        except (OSError, UnidentifiedImageError) as exc:
            raise InputError(f"unreadable {kind} image ({exc})", image_path) from None
        cam = cameras[c]
        if array.shape != (cam.height, cam.width):
            raise InputError(f"image is {array.shape}, camera {names[c]} is {(cam.height, cam.width)}", image_path)
        return array.astype(dtype)

    shape = (len(cameras), frames, cameras[0].height, cameras[0].width)
    if any((c.height, c.width) != shape[2:] for c in cameras):
        raise InputError("the cameras of a capture must share one image size", path)
    depth = np.zeros(shape, np.float32)
    for c in tqdm(range(len(cameras)), desc="reading depth", unit="camera", disable=not progress, leave=False):
        for t in range(frames):
            depth[c, t] = load("depth", c, t, np.float64) * unit
    mask = None
    if (folder / "mask").is_dir():
        mask = np.zeros(shape, bool)
        for c in range(len(cameras)):
            for t in range(frames):
                mask[c, t] = load("mask", c, t, np.uint8) > 127
    moving = None if all(p is None for p in paths) else [p or [c] * frames for p, c in zip(paths, cameras)]
    return Capture(depth=depth, cameras=cameras, fps=fps, names=names, mask=mask, meta=meta, paths=moving)


def _camera_path(spec: dict, camera: Camera, frames: int) -> list[Camera] | None:
    """A moving camera's per-frame poses (its "path"), with its own intrinsics; None if static."""
    if "path" not in spec:
        return None
    path = spec["path"]
    if not isinstance(path, list) or len(path) != frames:
        raise InputError(f"its path must list one pose per frame ({frames})")
    intrinsics = {"fov_deg": camera.fov_deg, "width": camera.width, "height": camera.height}
    poses = []
    for t, pose in enumerate(path):
        if not isinstance(pose, dict) or "rotation" not in pose:
            raise InputError(f"path frame {t} needs position and rotation")
        try:
            poses.append(Camera.from_dict({**pose, **intrinsics}))
        except InputError as exc:
            raise InputError(f"path frame {t}: {exc}") from None
    return poses


def capture_points(
    capture: Capture, flying_pixels: bool = True, progress: bool = False
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Every camera back-projected and merged per frame: T x (N_t, 3) world points and T x (N_t,)
    flat pixel ids (camera * H * W + row * W + column); flying pixels dropped first (optional)."""
    from tqdm import tqdm

    from h4d.geometry.segment import drop_flying_pixels

    count, frames, height, width = capture.depth.shape
    points, pixels = [], []
    for t in tqdm(range(frames), desc="back-projection", unit="frame", disable=not progress, leave=False):
        frame_points, frame_pixels = [], []
        for c in range(count):
            depth = capture.depth[c, t].astype(np.float64)
            if flying_pixels:
                depth = drop_flying_pixels(depth)
            valid = (depth > 0).reshape(-1)
            frame_points.append(back_project(depth, capture.camera(c, t)))
            frame_pixels.append(c * height * width + np.flatnonzero(valid))
        points.append(np.concatenate(frame_points).astype(np.float32))
        pixels.append(np.concatenate(frame_pixels))
    return points, pixels


def segmentation_scores(capture: Capture, pixels: list[np.ndarray], masks: list[np.ndarray]) -> dict[str, float]:
    """Person-point precision and recall of per-frame kept-point `masks` (over the points of
    `capture_points`, whose flat pixel ids are `pixels`) against the capture's rendered masks,
    and the lowest recall of a frame that sees the person (`frame_recall_min`: a limb lost in a
    few frames costs the bodies there far more than the window's recall shows)."""
    if capture.mask is None:
        raise InputError("the capture has no person masks to score against (rendered captures have them)")
    truth = [capture.mask[:, t].reshape(-1)[pixels[t]] for t in range(len(pixels))]
    hits = [int((m & g).sum()) for m, g in zip(masks, truth)]
    frame_recall = [h / int(g.sum()) for h, g in zip(hits, truth) if g.any()]
    return {
        "precision": sum(hits) / max(1, sum(int(m.sum()) for m in masks)),
        "recall": sum(hits) / max(1, sum(int(g.sum()) for g in truth)),
        "frame_recall_min": min(frame_recall, default=1.0),
    }


def render_window(
    world_vertices: np.ndarray, faces: np.ndarray, config: CaptureConfig, seed: int = 0, progress=None
) -> tuple[np.ndarray, np.ndarray, list[Camera]]:
    """(T, V, 3) clothed world meshes -> (C, T, H, W) depth (m), (C, T, H, W) person masks and
    the cameras: the recording of `config` (mounted cameras; `render_recording` for handheld
    ones), seeded. `progress` (callable, optional) is called once per rendered frame."""
    if config.handheld:
        raise InputError("handheld cameras move: render_recording returns their per-frame poses")
    capture = render_recording(world_vertices, faces, config, seed, progress=progress)
    return capture.depth, capture.mask, capture.cameras


def render_recording(
    world_vertices: np.ndarray,
    faces: np.ndarray,
    config: CaptureConfig,
    seed: int = 0,
    fps: float = 30.0,
    progress=None,
) -> Capture:
    """(T, V, 3) clothed world meshes -> the Capture of `config` (depth, person masks, cameras
    and, for handheld ones, every frame's pose), seeded."""
    world_vertices = np.asarray(world_vertices, np.float64)
    if world_vertices.ndim != 3 or world_vertices.shape[-1] != 3 or not np.isfinite(world_vertices).all():
        raise InputError(f"render_window needs finite (T, V, 3) vertices, got {world_vertices.shape}")
    rng = np.random.default_rng(seed)
    cameras = capture_cameras(world_vertices, config, rng)
    room = make_room(world_vertices, rng, np.array([c.position for c in cameras])) if config.room else None
    frames = len(world_vertices)
    paths = None
    if config.handheld:  # drawn after the room, so a mounted recording of the same seed is unchanged
        low, high = world_vertices.reshape(-1, 3).min(0), world_vertices.reshape(-1, 3).max(0)
        centre = world_vertices.mean(1).mean(0)
        target = np.array([centre[0], low[1] + 0.5 * (high[1] - low[1]), centre[2]])
        paths = handheld_paths(cameras, target, frames, rng, fps)
    capture = Capture(
        depth=np.zeros((len(cameras), frames, cameras[0].height, cameras[0].width), np.float32),
        cameras=cameras,
        fps=fps,
        names=_camera_names(len(cameras)),
        mask=np.zeros((len(cameras), frames, cameras[0].height, cameras[0].width), bool),
        paths=paths,
    )
    for t, vertices in enumerate(world_vertices):
        for c in range(len(cameras)):
            capture.depth[c, t], capture.mask[c, t] = render_capture_frame(
                vertices, faces, room, capture.camera(c, t), config, rng
            )
        if progress is not None:
            progress()
    return capture
