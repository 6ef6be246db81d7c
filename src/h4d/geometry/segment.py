"""The person in a depth recording: floor, walls and furniture removed, flying pixels dropped.

    depth = drop_flying_pixels(depth)                        # (H, W) metres, 0 = no measurement
    result = segment_person(frames)                          # frames: T x (N_t, 3) world points
    person_t = frames[t][result.masks[t]]                    # the person's points in frame t
    result.floor, result.up                                  # the floor plane, the up it implies

A recording of a person holds the room too. The steps, each one robust on its own:

1. **Planes.** The large planes of the scene (floor, walls; found by RANSAC on the points of a
   few frames, each holding at least `min_plane_fraction` of them) are removed from every
   frame, with a band of `plane_threshold_m` (depth noise at 3-4 m is 1-3 cm). A plane is room
   when its largest connected piece, in the frame that holds most of it, spreads at least
   `min_plane_spread_m` (standard deviation) along both of its axes, so that a person's back or
   a table top is not one; or at least `min_bounding_spread_m` when it bounds the scene (at
   most `max_beyond_fraction` of the points beyond it: a floor or a wall seen as a strip; a
   plane through the person has the room, or the rest of the body, on both sides).
2. **Clusters.** What is left is split, per frame, into connected components of
   `voxel_m` voxels (26-neighbourhood); components of consecutive frames within a voxel of
   each other are one object over time. The person is the object with the most points that
   move over the whole recording: points in voxels that (with their 26 neighbours) are empty
   in at least `1 - static_fraction` of the frames (of the frames a camera looked at them,
   when moving cameras' poses are given: in its image and no further than the furthest point
   it measured) (furniture and what is left of the walls are occupied in every frame). So a
   person who stands still for a while is still the one who moved, a still person stays
   whole (the component is kept, not its moving voxels) and a still object not touching the
   person is dropped; with nothing moving, the largest object is kept. In each frame its
   component linked to the neighbouring frame's choice is kept: the most moving of those at
   least a quarter of that choice's size (not a few stray pixels beside the silhouette; with
   none, the person is out of view in that frame), with the pieces a gap split off it (an arm
   whose shoulder is hidden, a shin whose knee is): those that move and touched what was kept
   in the neighbouring frame, and those of the person's object over time, moving or still (the
   leg the person stands on), at most half the body's size and within `piece_gap_m` of it.
   Inside `bbox` (when given) only components that reach into it count.
   A background-only recording (`background`), when there is one, is removed first (voxels it
   occupies, grown by one).
3. **Outliers.** Points of the person with fewer than `min_neighbours` others within
   `radius_m` (stray flying pixels that touch the silhouette) are dropped.
4. **Floor and up.** The floor is the removed plane that the person stands on (the person on
   one side of it, its lowest point within `floor_gap_m`); its normal towards the person is
   the up direction, so a recording whose extrinsics are not Y-up is still read correctly.
   `up` (when given) only picks among the planes within 30 degrees of it.

Flying pixels (a depth between the foreground and the background at a silhouette edge) are
dropped in the image before back-projection: a pixel whose depth is further than
`max(edge_m, edge_ratio * depth)` from every one of its 8 neighbours is on no surface.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from h4d.errors import InputError
from h4d.geometry.plane import Plane, fit_plane


@dataclass
class SegmentConfig:
    plane_threshold_m: float = 0.05
    min_plane_fraction: float = 0.05  # a plane removed as room holds at least this share of the points
    min_plane_spread_m: float = 0.5  # ... and its inliers spread this far (std) both ways: a wall, not a back
    min_bounding_spread_m: float = 0.35  # ... or this far (a 1.2 m box face: 0.35) if the scene is on one side
    max_beyond_fraction: float = 0.01  # "on one side": at most this share of the points beyond it
    max_planes: int = 6
    voxel_m: float = 0.05
    static_fraction: float = 0.8  # occupied in at least this share of the frames = does not move
    piece_gap_m: float = 0.5  # a piece of the person's object this close to the body (and small) is kept
    min_neighbours: int = 3
    radius_m: float = 0.04
    floor_gap_m: float = 0.25  # the person's lowest point is at most this far above the floor
    up: tuple[float, float, float] | None = None  # world up if known (planes within 30 degrees)
    bbox: tuple[float, float, float, float, float, float] | None = None  # xmin ymin zmin xmax ymax zmax
    seed: int = 0

    def __post_init__(self) -> None:
        positive = {
            "plane_threshold_m": self.plane_threshold_m,
            "min_bounding_spread_m": self.min_bounding_spread_m,
            "voxel_m": self.voxel_m,
            "radius_m": self.radius_m,
            "floor_gap_m": self.floor_gap_m,
            "piece_gap_m": self.piece_gap_m,
        }
        bad = [name for name, value in positive.items() if not (np.isfinite(value) and value > 0)]
        if bad:
            raise InputError(f"segmentation settings must be positive: {', '.join(bad)}")
        if not 0 < self.min_plane_fraction < 1 or not 0 < self.static_fraction <= 1:
            raise InputError("min_plane_fraction must be in (0, 1) and static_fraction in (0, 1]")
        if not 0 <= self.max_beyond_fraction < 1:
            raise InputError("max_beyond_fraction must be in [0, 1)")
        if self.bbox is not None:
            box = np.asarray(self.bbox, np.float64)
            if box.shape != (6,) or not np.isfinite(box).all() or (box[3:] <= box[:3]).any():
                raise InputError(f"bbox must be xmin ymin zmin xmax ymax zmax with max > min, got {self.bbox}")


@dataclass
class Segmentation:
    masks: list[np.ndarray]  # per frame (N_t,) bool: the person's points
    planes: list[Plane]  # the room's planes that were removed
    floor: Plane | None  # the plane the person stands on (normal = up), None if none was found
    up: np.ndarray | None  # (3,) unit
    stats: dict = field(default_factory=dict)


def drop_flying_pixels(depth: np.ndarray, edge_ratio: float = 0.03, edge_m: float = 0.03) -> np.ndarray:
    """(H, W) depth in metres (0 or NaN = none) -> the same with flying pixels set to 0: a pixel
    further than max(edge_m, edge_ratio * depth) from all 8 neighbours (missing ones count as far)."""
    depth = np.asarray(depth, np.float64)
    if depth.ndim != 2:
        raise InputError(f"a depth image must be (H, W), got {depth.shape}")
    valid = np.isfinite(depth) & (depth > 0)
    d = np.where(valid, depth, np.inf)
    padded = np.pad(d, 1, constant_values=np.inf)
    height, width = depth.shape
    closest = np.full(depth.shape, np.inf)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dy == 0 and dx == 0:
                continue
            neighbour = padded[1 + dy : 1 + dy + height, 1 + dx : 1 + dx + width]
            with np.errstate(invalid="ignore"):
                closest = np.minimum(closest, np.abs(np.where(np.isfinite(neighbour), neighbour - d, np.inf)))
    tolerance = np.maximum(edge_m, edge_ratio * np.where(valid, depth, 0.0))
    flying = valid & ~(closest <= tolerance)
    return np.where(valid & ~flying, depth, 0.0)


def _spread(points: np.ndarray, cell: float) -> float:
    """The 2nd principal standard deviation of the largest connected piece of points on a plane
    (8-connected cells of `cell` m, or of twice the points' mean spacing where they are sparser):
    a wall is one piece; a box face and a person's back that happen to lie in one plane are two."""
    from scipy import ndimage

    if len(points) < 3:
        return 0.0
    centre = points.mean(0)
    _, _, axes = np.linalg.svd(points - centre, full_matrices=False)
    flat = (points - centre) @ axes[:2].T
    extent = flat.max(0) - flat.min(0)
    cell = max(cell, 2.0 * float(np.sqrt(extent.prod() / len(points))))
    cells = np.floor((flat - flat.min(0)) / cell).astype(np.int64)
    grid = np.zeros(tuple(cells.max(0) + 1), dtype=bool)
    grid[cells[:, 0], cells[:, 1]] = True
    labels, _ = ndimage.label(grid, structure=np.ones((3, 3), dtype=bool))
    piece = labels[cells[:, 0], cells[:, 1]]
    piece = points[piece == np.bincount(piece).argmax()]
    if len(piece) < 3:
        return 0.0
    spread = np.linalg.svd(piece - piece.mean(0), full_matrices=False, compute_uv=False)
    return float(spread[1] / np.sqrt(len(piece)))


def _room_planes(sample: np.ndarray, sample_frame: np.ndarray, config: SegmentConfig) -> list[Plane]:
    """The room's planes in `sample` (N, 3) points of a few frames (`sample_frame` (N,) which)."""
    planes, rest = [], np.arange(len(sample))
    need = config.min_plane_fraction * len(sample)
    for k in range(config.max_planes):
        plane = fit_plane(sample[rest], config.plane_threshold_m, iterations=300, seed=config.seed + k)
        if plane is None:
            break
        near = np.abs(plane.distance(sample[rest])) < config.plane_threshold_m
        if near.sum() < need:
            break
        # its spread in the frame that holds most of it: a person moving along a plane over the
        # frames is wider than the person
        inliers = rest[near]
        frame = np.bincount(sample_frame[inliers]).argmax()
        spread = _spread(sample[inliers[sample_frame[inliers] == frame]], 2 * config.voxel_m)
        # a floor or wall bounds the scene: (almost) nothing of the whole sample lies beyond it
        distance = plane.distance(sample)
        beyond = min((distance > config.plane_threshold_m).sum(), (distance < -config.plane_threshold_m).sum())
        bounds = beyond <= config.max_beyond_fraction * len(sample)
        if spread >= config.min_plane_spread_m or (bounds and spread >= config.min_bounding_spread_m):
            planes.append(plane)
        rest = rest[~near]
        if len(rest) < 3:
            break
    return planes


def _voxel_keys(points: np.ndarray, origin: np.ndarray, size: float) -> np.ndarray:
    return np.floor((points - origin) / size).astype(np.int64)


def _pack(keys: np.ndarray) -> np.ndarray:
    """(N, 3) non-negative voxel indices -> (N,) int64 ids (21 bits per axis)."""
    return (keys[:, 0] << 42) | (keys[:, 1] << 21) | keys[:, 2]


def _unpack(ids: np.ndarray) -> np.ndarray:
    """(N,) packed ids -> (N, 3) voxel indices."""
    return np.stack([(ids >> 42) & 0x1FFFFF, (ids >> 21) & 0x1FFFFF, ids & 0x1FFFFF], 1)


_STEPS = np.stack(np.meshgrid([-1, 0, 1], [-1, 0, 1], [-1, 0, 1], indexing="ij"), -1).reshape(-1, 3)


def _around(ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N,) packed voxel ids -> (27 N',) packed ids of each voxel and its 26 neighbours (those
    inside the grid) and (27 N',) which input voxel each came from."""
    around = (_unpack(ids)[:, None] + _STEPS[None]).reshape(-1, 3)
    source = np.repeat(np.arange(len(ids)), len(_STEPS))
    valid = (around >= 0).all(1)
    return _pack(around[valid]), source[valid]


def _grown(ids: np.ndarray) -> np.ndarray:
    """Packed voxel ids and their 26 neighbours."""
    return np.unique(_around(ids)[0])


def _components(keys: np.ndarray) -> np.ndarray:
    """(N, 3) voxel indices -> (N,) component label of each point (26-connected voxels)."""
    from scipy import ndimage

    low = keys.min(0)
    shifted = keys - low
    grid = np.zeros(tuple(shifted.max(0) + 1), dtype=bool)
    grid[shifted[:, 0], shifted[:, 1], shifted[:, 2]] = True
    labels, _ = ndimage.label(grid, structure=np.ones((3, 3, 3), dtype=bool))
    return labels[shifted[:, 0], shifted[:, 1], shifted[:, 2]]


def _outliers(points: np.ndarray, radius: float, need: int) -> np.ndarray:
    """(N,) True for points with fewer than `need` other points within `radius`."""
    from scipy.spatial import cKDTree

    if len(points) == 0:
        return np.zeros(0, dtype=bool)
    tree = cKDTree(points)
    counts = np.asarray(tree.query_ball_point(points, radius, return_length=True)) - 1
    return counts < need


def _check_frames(frames) -> list[np.ndarray]:
    if len(frames) == 0:
        raise InputError("segmentation needs at least one frame")
    out = []
    for t, frame in enumerate(frames):
        frame = np.asarray(frame, np.float64)
        if frame.ndim != 2 or frame.shape[1] != 3:
            raise InputError(f"frame {t}: points must be (N, 3), got {frame.shape}")
        if not np.isfinite(frame).all():
            raise InputError(f"frame {t}: the points contain NaN or infinite values")
        out.append(frame)
    if sum(len(f) for f in out) < 3:
        raise InputError("the recording holds fewer than 3 points")
    return out


def _observed_counts(ids: np.ndarray, origin: np.ndarray, size: float, views, frames: list[np.ndarray]) -> np.ndarray:
    """In how many frames each packed voxel's centre lies in the image of one of that frame's
    cameras (in front of it, and no further than the furthest of the frame's points in that
    image: a sensor's range ends there): `views` T lists of h4d.geometry.depth.Camera."""
    centres = origin + (_unpack(ids) + 0.5) * size

    counts = np.zeros(len(ids), np.int64)
    for cameras, frame in zip(views, frames):
        seen = np.zeros(len(ids), dtype=bool)
        for camera in cameras:
            inside, depth = camera.in_image(frame)
            if not inside.any():
                continue
            visible, centre_depth = camera.in_image(centres)
            seen |= visible & (centre_depth <= depth[inside].max() + size)
        counts += seen
    return counts


def segment_person(
    frames,
    config: SegmentConfig | None = None,
    background: np.ndarray | None = None,
    progress: bool = False,
    views=None,
) -> Segmentation:
    """T frames of world points (N_t, 3) of a scene -> which points are the person (see the
    module's docstring); `background` (M, 3): points of the same scene without the person;
    `progress`: a tqdm bar over the frames; `views` (moving cameras): per frame the cameras
    that saw it (h4d.geometry.depth.Camera), so that furniture a camera turned away from is
    not taken for motion: a voxel is still when occupied in `static_fraction` of the frames
    in which a camera looked at it."""
    config = config or SegmentConfig()
    frames = _check_frames(frames)
    rng = np.random.default_rng(config.seed)
    every = np.concatenate(frames)
    origin = every.min(0) - 2 * config.voxel_m
    if background is not None:
        background = _check_frames([background])[0]
        origin = np.minimum(origin, background.min(0) - 2 * config.voxel_m)
    # the room's planes, from the points of up to 5 frames spread over the recording
    picks = np.unique(np.linspace(0, len(frames) - 1, min(5, len(frames))).round().astype(int))
    sample = np.concatenate([frames[t] for t in picks])
    sample_frame = np.repeat(np.arange(len(picks)), [len(frames[t]) for t in picks])
    if len(sample) > 200_000:
        keep = rng.choice(len(sample), 200_000, replace=False)
        sample, sample_frame = sample[keep], sample_frame[keep]
    planes = _room_planes(sample, sample_frame, config)

    def off_planes(points: np.ndarray) -> np.ndarray:
        keep = np.ones(len(points), dtype=bool)
        for plane in planes:
            keep &= np.abs(plane.distance(points)) >= config.plane_threshold_m
        return keep

    keys = [_voxel_keys(f, origin, config.voxel_m) for f in frames]
    ids = [_pack(k) for k in keys]
    # how many frames each voxel is occupied in: what does not move
    # a voxel counts as occupied in a frame when it or a neighbour is: depth noise that moves a
    # still wall's points across voxel boundaries from frame to frame is not motion
    unique, counts = np.unique(np.concatenate([_grown(np.unique(i)) for i in ids]), return_counts=True)
    looked_at = np.full(len(unique), len(frames))
    if views is not None:
        if len(views) != len(frames):
            raise InputError(f"{len(views)} frames of cameras for {len(frames)} frames of points")
        # (at least the frames it was occupied in: a voxel at an image's edge)
        looked_at = np.maximum(_observed_counts(unique, origin, config.voxel_m, views, frames), counts)
    static_ids = unique[counts >= config.static_fraction * looked_at] if len(frames) > 1 else unique[:0]
    removed = (
        _grown(np.unique(_pack(_voxel_keys(background, origin, config.voxel_m)))) if background is not None else None
    )
    box = None if config.bbox is None else np.asarray(config.bbox, np.float64)
    # every frame's components, each with its moving points and size (inside the box)
    parts = []
    from tqdm import tqdm

    for frame, frame_keys, frame_ids in tqdm(
        list(zip(frames, keys, ids)), desc="segmentation", unit="frame", disable=not progress, leave=False
    ):
        candidate = off_planes(frame)
        if removed is not None:
            candidate &= ~np.isin(frame_ids, removed)
        index = np.flatnonzero(candidate)
        labels = _components(frame_keys[index]) if len(index) else np.zeros(0, np.int64)
        inside = np.ones(len(index), dtype=bool)
        if box is not None:
            inside = ((frame[index] >= box[:3]) & (frame[index] <= box[3:])).all(1)
        moving = ~np.isin(frame_ids[index], static_ids) & inside
        size = np.bincount(labels, weights=inside.astype(np.float64), minlength=1)
        score = np.bincount(labels, weights=moving.astype(np.float64), minlength=len(size))
        size[0] = score[0] = 0  # label 0 is the empty grid
        parts.append((index, labels, size, score, frame_ids[index]))
    masks = _follow_person(frames, parts, config)
    person = np.concatenate([f[m] for f, m in zip(frames, masks)]) if any(m.any() for m in masks) else None
    floor, up = _floor(planes, person, config)
    stats = {
        "frames": len(frames),
        "planes": len(planes),
        "points": int(sum(len(f) for f in frames)),
        "person_points": int(sum(int(m.sum()) for m in masks)),
        "empty_frames": [t for t, m in enumerate(masks) if not m.any()],
    }
    return Segmentation(masks=masks, planes=planes, floor=floor, up=up, stats=stats)


def _links(previous_ids: np.ndarray, previous_labels: np.ndarray, ids: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """(K, 2) pairs (label in the previous frame, label in this one) of components that come
    within one voxel of each other: the same object one frame on (packed voxel ids per point)."""
    if len(previous_ids) == 0 or len(ids) == 0:
        return np.zeros((0, 2), np.int64)
    pairs = np.unique(np.stack([previous_ids, previous_labels], 1), axis=0)
    grown, source = _around(pairs[:, 0])
    grown_labels = pairs[source, 1]
    order = np.argsort(grown, kind="stable")
    grown, grown_labels = grown[order], grown_labels[order]
    current = np.unique(np.stack([ids, labels], 1), axis=0)
    low = np.searchsorted(grown, current[:, 0], "left")
    count = np.searchsorted(grown, current[:, 0], "right") - low
    found = [np.stack([grown_labels[low[count > j] + j], current[count > j, 1]], 1) for j in range(int(count.max()))]
    return np.unique(np.concatenate(found), axis=0) if found else np.zeros((0, 2), np.int64)


def _follow_person(frames: list[np.ndarray], parts: list[tuple], config: SegmentConfig) -> list[np.ndarray]:
    """Per frame (N_t,) bool: the person's points. Components of consecutive frames within a
    voxel of each other are one object over time; the person is the object with the most moving
    points over the whole recording (so a person who stands still for a while is still the one
    who moved), else the largest. In each frame its component linked to the neighbouring frame's
    choice is kept (the most moving, then the largest, where several are), starting from the
    frame where it moves most, with the pieces a gap split off it (moving, or close by)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    offsets = np.cumsum([0] + [len(part[2]) for part in parts])
    nodes = int(offsets[-1])
    size = np.concatenate([part[2] for part in parts])
    score = np.concatenate([part[3] for part in parts])
    if size.max(initial=0) <= 0:
        return [np.zeros(len(frame), dtype=bool) for frame in frames]
    order = score * (size.max() + 1) + size  # the most moving, then the largest
    edges = [np.zeros((0, 2), np.int64)]
    for t in range(1, len(parts)):
        (_, previous_labels, *_, previous_ids), (_, labels, *_, ids) = parts[t - 1], parts[t]
        pairs = _links(previous_ids, previous_labels, ids, labels)
        pairs = pairs[(size[offsets[t - 1] + pairs[:, 0]] > 0) & (size[offsets[t] + pairs[:, 1]] > 0)]
        edges.append(np.stack([offsets[t - 1] + pairs[:, 0], offsets[t] + pairs[:, 1]], 1))
    edges = np.concatenate(edges)
    graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(nodes, nodes))
    _, track = connected_components(graph, directed=False)
    track_score = np.bincount(track, weights=score)
    track_size = np.bincount(track, weights=size)
    person = int(track_score.argmax()) if track_score.max() > 0 else int(track_size.argmax())
    member = (track == person) & (size > 0)
    # the component of each frame: from the frame where the person moves most, one frame at a
    # time, among the components linked to the neighbour's choice and at least a quarter of its
    # size (not a few stray pixels beside the silhouette; none such: the person is not in view),
    # the most moving, then the largest
    rank = np.where(member & (size >= 0.25 * size[member].max()), order, -1.0)
    start = int(np.searchsorted(offsets, rank.argmax(), "right")) - 1
    linked = {(int(a), int(b)) for a, b in edges}
    linked |= {(b, a) for a, b in linked}
    chosen: dict[int, int] = {start: int(rank.argmax())}  # frame -> node
    kept: dict[int, list[int]] = {start: [chosen[start]]}
    for t in list(range(start + 1, len(parts))) + list(range(start - 1, -1, -1)):
        near = t - 1 if t > start else t + 1
        members = offsets[t] + np.flatnonzero(member[offsets[t] : offsets[t + 1]])
        if not len(members):
            continue
        # (the size to compare with: the last choice on the way here, also across frames where
        # the person was hidden, so that the crumbs left in such a frame are not taken for them)
        candidates, reference = members, size[chosen[min(chosen, key=lambda f: abs(f - t))]]
        if near in chosen:
            follows = np.asarray([k for k in members if (chosen[near], k) in linked], np.int64)
            candidates = follows if len(follows) else members
            reference = size[chosen[near]]
        candidates = candidates[size[candidates] >= 0.25 * reference]
        if not len(candidates):  # only crumbs of what the neighbour kept: the person is hidden here
            continue
        chosen[t] = int(candidates[order[candidates].argmax()])
        # with it, the pieces a limb's gap split off that move: linked to what was kept beside
        pieces = [
            int(k)
            for k in members
            if k != chosen[t] and score[k] >= 0.5 * size[k] and any((j, k) in linked for j in kept.get(near, []))
        ]
        kept[t] = [chosen[t]] + pieces
    for t in kept:  # and the close ones, still (the leg the person stands on, its knee hidden) or not
        kept[t] += _nearby_pieces(frames[t], parts[t], offsets[t], member, size, kept[t], config)
    masks = [np.zeros(len(frame), dtype=bool) for frame in frames]
    for t, nodes_t in kept.items():
        index, labels = parts[t][0], parts[t][1]
        keep = index[np.isin(labels, np.asarray(nodes_t) - offsets[t])]
        keep = keep[~_outliers(frames[t][keep], config.radius_m, config.min_neighbours)]
        masks[t][keep] = True
    return masks


def _nearby_pieces(
    points: np.ndarray,
    part: tuple,
    offset: int,
    member: np.ndarray,
    size: np.ndarray,
    kept: list[int],
    config: SegmentConfig,
) -> list[int]:
    """The graph nodes of one frame's other pieces of the person's track, moving or still: at
    most half the size of the body kept (`kept[0]`) and within `piece_gap_m` of it. Only pieces
    of the track qualify (linked over time to the person's component: a piece of it split off
    by a gap); a still box the person touched once is larger, or left behind once they step away."""
    from scipy.spatial import cKDTree

    index, labels = part[0], part[1]
    nodes = offset + np.flatnonzero(member[offset : offset + len(part[2])])
    small = [int(k) for k in nodes if k not in kept and 0 < size[k] <= 0.5 * size[kept[0]]]
    if not small:
        return []
    body = cKDTree(points[index[labels == kept[0] - offset]])
    candidate = np.isin(labels, np.asarray(small) - offset)  # every small piece's points, one query
    gap, _ = body.query(points[index[candidate]], distance_upper_bound=config.piece_gap_m)
    near = np.unique(labels[candidate][np.isfinite(gap)])
    return [int(k) + offset for k in near]


def _floor(
    planes: list[Plane], person: np.ndarray | None, config: SegmentConfig
) -> tuple[Plane | None, np.ndarray | None]:
    if person is None or not planes:
        return None, None
    hint = None if config.up is None else np.asarray(config.up, np.float64) / np.linalg.norm(config.up)
    best, best_inliers = None, -1
    for plane in planes:
        oriented = plane if np.median(plane.distance(person)) > 0 else plane.flipped()
        if hint is not None and oriented.normal @ hint < np.cos(np.radians(30)):
            continue
        height = oriented.distance(person)
        stands = (height > -config.plane_threshold_m).mean() > 0.99 and np.quantile(height, 0.001) < config.floor_gap_m
        if stands and oriented.inliers > best_inliers:
            best, best_inliers = oriented, oriented.inliers
    return best, None if best is None else best.normal.copy()
