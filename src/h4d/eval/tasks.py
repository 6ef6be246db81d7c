"""The tasks of PROTOCOL.md on a built CMU-Open4D folder, each a function of (model,
dataset, options) -> {method: mean scores}. `h4d.eval.benchmark` runs them and writes the
tables; every window index, mask and pair comes from the dataset's stored evaluation sets.

Fitting tasks take a `FitConfig` (the reference protocol, or the fast variant) and the
same per-window seed for every method, so methods differ only in what they are.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
from tqdm import tqdm

from h4d.apps.reconstruct import reconstruct_window
from h4d.apps.retarget import swap_codes
from h4d.data.compose import pose_window
from h4d.data.store import load_windows
from h4d.eval.metrics import surface_scores
from h4d.eval.recovery import evenly_spaced_frames
from h4d.eval.scoring import body_scores, mean_scores
from h4d.fit.autodecode import FitConfig
from h4d.fit.baselines import extrapolate_poses, fit_per_frame, interpolate_poses
from h4d.fit.observations import Observations


@dataclass
class TaskOptions:
    windows: int = 0  # first N windows of the task's range (0: the protocol's count)
    task_windows: dict = field(default_factory=dict)  # per-task caps (task name -> N), over `windows`
    recovery_windows: int = 0  # feed-forward recovery's own cap (cheap: --quick scores more windows there)
    fit: FitConfig | None = None  # the auto-decoding protocol (default: the reference)
    init: str = "random"  # "random": the reference N(0, 0.01); "encoder": start from the feed-forward codes
    surface_frames: int = 4  # frames per window scored with IoU / Chamfer (evenly spaced; 0 = all 30)
    surface_points: int = 100_000
    per_frame_iterations: int = 200
    n_points: int = 1024  # points per frame the encoder sees
    depth_size: int = 512  # spatial completion's depth images (PROTOCOL.md: 512 x 512)
    runtime_windows: int = 20  # PROTOCOL.md: medians over 20 windows
    runtime_fit_windows: int = 3  # fitting is timed on fewer (the reference takes ~30 min per window here)
    capture_scale: float = 1.0  # the captures task's image size factor (the sensors' own sizes at 1)
    capture_setups: tuple[str, ...] = ()  # labels of CAPTURE_SETUPS to run (empty = all)
    capture_fit: FitConfig | None = None  # the captures task's fit (None: FitConfig.fast(), from the encoder)
    progress: bool = True

    def cap(self, task: str) -> int:
        """The window cap of a task (0 = the protocol's count). Task names are the benchmark's
        (recovery, reconstruction, retargeting, completion, prediction, spatial, noise,
        sequences, novel) or the dataset's (temporal_completion, ...)."""
        aliases = {
            "temporal_completion": "completion",
            "future_prediction": "prediction",
            "spatial_completion": "spatial",
            "noise_robustness": "noise",
            "novel_motions": "novel",
        }
        return int(self.task_windows.get(aliases.get(task, task), self.windows))

    def recovery_cap(self) -> int:
        """Feed-forward recovery's window cap: its task cap, else its own, else `windows`."""
        return int(self.task_windows.get("recovery", self.recovery_windows or self.windows or 0))


def _range(dataset, task: str, options: TaskOptions) -> range:
    tasks = dataset_tasks(dataset)
    first, last = tasks.get(task, [0, len(dataset)])
    cap = options.cap(task)
    if cap:
        last = min(last, first + cap)
    return range(first, last)


PREDICTION_OBSERVED = 20  # PROTOCOL.md: future prediction observes frames 0-19 and scores 20-29


def observation_masks(dataset, task: str) -> np.ndarray:
    """(len(dataset), 30) bool: the frames each window of a fitting task observes
    (PROTOCOL.md): temporal completion the stored masks, future prediction frames 0-19,
    every other task all frames. Read once per task, not per window."""
    if task == "temporal_completion":
        return load_windows(dataset.root)[f"{dataset.split}.completion_observed"].astype(bool)
    observed = np.arange(30) < PREDICTION_OBSERVED if task == "future_prediction" else np.ones(30, bool)
    return np.broadcast_to(observed, (len(dataset), 30))


def dataset_tasks(dataset) -> dict[str, list[int]]:
    tasks = dataset.manifest.get("eval_sets", {}).get(dataset.split, {}).get("tasks")
    if tasks:
        return tasks
    n, small = len(dataset), min(len(dataset), 100)
    return {
        "reconstruction": [0, n],
        "recovery": [0, n],
        "temporal_completion": [0, small],
        "future_prediction": [0, small],
        "spatial_completion": [0, small],
        "noise_robustness": [0, min(n, 50)],
    }


def _body(model, betas: np.ndarray, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    with torch.no_grad():
        out = model.body(torch.as_tensor(betas, dtype=torch.float32), torch.as_tensor(poses, dtype=torch.float32))
    return out.vertices.numpy(), out.keypoints.numpy()


def _bar(iterable, desc: str, options: TaskOptions):
    return tqdm(iterable, desc=desc, unit="window", disable=not options.progress, leave=False)


# ---------------------------------------------------------------------------- feed-forward
def surface_frames(options: TaskOptions) -> list[int]:
    """The frames of a window scored with IoU / Chamfer (`options.surface_frames`, evenly spaced)."""
    frames = evenly_spaced_frames(30, options.surface_frames)
    return list(range(30)) if frames is None else frames.tolist()


def true_centring_surface(model, stage: int, item: dict, index: int, options: TaskOptions):
    """One window reconstructed feed-forward with the true translation removed (the network's
    input frame) and its clothed surface against the truth: (result, row) with IoU and
    Chamfer on `surface_frames` and the clothed-vertex error (same topology) on every frame.
    Without Shape-Comp the clothed mesh is the naked body."""
    faces = model.body.faces.numpy()
    result = reconstruct_window(
        model,
        list(item["points"].numpy()),
        np.ones(30, bool),
        stage,
        n_points=options.n_points,
        seed=index,
        known_translation=np.zeros((30, 3)),
    )
    truth = item["vertices_clothed"].numpy()
    scores = [
        surface_scores(result.vertices_clothed[t], faces, truth[t], faces, options.surface_points, seed=index * 31 + t)
        for t in surface_frames(options)
    ]
    row = {k: float(np.mean([s[k] for s in scores])) for k in scores[0]}
    row["clothed_vertex_error_mm"] = float(np.linalg.norm(result.vertices_clothed - truth, axis=-1).mean() * 1000.0)
    return result, row


def reconstruction(model, stage: int, dataset, options: TaskOptions) -> dict:
    """4D reconstruction: the decoded clothed mesh against the true one (IoU, Chamfer) on
    `surface_frames` evenly spaced frames per window; and the naked body's recovery scores
    with the true translation removed (the network's input frame) and with it estimated."""
    surface, known, estimated, transl = [], [], [], []
    for index in _bar(_range(dataset, "reconstruction", options), "reconstruction", options):
        item = dataset[index]
        points = item["points"].numpy()
        trans = item["trans"].numpy()
        true_c, row = true_centring_surface(model, stage, item, index, options)
        surface.append(row)
        known.append(body_scores(true_c.vertices_naked, true_c.keypoints, item["vertices_naked"], item["keypoints"]))
        world = [p + t for p, t in zip(points, trans)]
        est = reconstruct_window(model, world, np.ones(30, bool), stage, n_points=options.n_points, seed=index)
        true_world = item["vertices_naked"].numpy() + trans[:, None]
        estimated.append(
            body_scores(
                est.vertices_naked + est.translation[:, None],
                est.keypoints + est.translation[:, None],
                true_world,
                item["keypoints"].numpy() + trans[:, None],
            )
        )
        transl.append(float(np.linalg.norm(est.translation - trans, axis=-1).mean() * 1000.0))
    est_scores = mean_scores(estimated)
    est_scores["translation_error_mm"] = float(np.mean(transl)) if transl else float("nan")
    return {
        "surface": mean_scores(surface),
        "body_true_centring": mean_scores(known),
        "body_estimated_centring": est_scores,
    }


def retargeting(model, stage: int, dataset, options: TaskOptions) -> dict:
    """Pairs (A, B): A's body and outfit moving with B's poses. Truth: A's shape and clothing
    (its pose-dependent term included) posed with B's poses. Naked-body scores and the
    clothed-vertex error (same topology, no alignment)."""
    pairs = load_windows(dataset.root)[f"{dataset.split}.retarget_pairs"]
    if options.cap("retargeting"):
        pairs = pairs[: options.cap("retargeting")]
    rows = [
        retarget_pair(model, stage, dataset, int(a), int(b), options.n_points)[0]
        for a, b in _bar(pairs, "retargeting", options)
    ]
    return {"H4D (code swap)": mean_scores(rows)}


def retarget_pair(model, stage: int, dataset, a: int, b: int, n_points: int = 1024):
    """One pair: (scores, decoded clothed (T, V, 3), naked (T, V, 3), keypoints (T, 45, 3),
    the truth window {vertices_naked, vertices_clothed, keypoints})."""
    item_a, item_b = dataset[a], dataset[b]
    options = TaskOptions(n_points=n_points)
    with torch.no_grad():
        codes, shape_aux = swap_codes(model.encode(_points(item_a, options)), model.encode(_points(item_b, options)))
        d = model.decode(codes, stage=stage, shape_aux=shape_aux)
    identity = item_a["identity"]
    ids = dataset.identities
    truth = pose_window(
        model.body,
        dataset.pose_offsets_fn,
        identity,
        torch.as_tensor(ids.betas[identity]),
        torch.as_tensor(ids.offsets[identity]),
        item_b["poses"],
    )
    row = body_scores(d.vertices_naked[0], d.keypoints[0], truth["vertices_naked"], truth["keypoints"])
    clothed = d.vertices_clothed if d.vertices_clothed is not None else d.vertices_naked
    row["clothed_vertex_error_mm"] = float((clothed[0] - truth["vertices_clothed"]).norm(dim=-1).mean() * 1000.0)
    return row, clothed[0].numpy(), d.vertices_naked[0].numpy(), d.keypoints[0].numpy(), truth


def _points(item: dict, options: TaskOptions) -> torch.Tensor:
    """The encoder's input: `n_points` of each frame's stored points, as reconstruct_window draws them."""
    from h4d.apps.reconstruct import resample_points

    rng = np.random.default_rng(0)
    frames = [resample_points(f, options.n_points, rng) for f in item["points"].numpy()]
    return torch.from_numpy(np.stack(frames))[None]


# ---------------------------------------------------------------------------- fitting
def fit_window(
    model, stage: int, item: dict, observed: np.ndarray, options: TaskOptions, seed: int, noise_mm: float = 0.0
) -> tuple[dict, np.ndarray]:
    """H4D auto-decoding of one window with the mask; returns the window result and the
    (possibly noisy) points it saw."""
    points = item["points"].numpy().astype(np.float64)
    if noise_mm:
        points = points + np.random.default_rng(seed).normal(scale=noise_mm / 1000.0, size=points.shape)
    fit = options.fit or FitConfig()
    result = reconstruct_window(
        model,
        list(points),
        observed,
        stage,
        refine=fit,
        n_points=options.n_points,
        seed=seed,
        known_translation=np.zeros((30, 3)),
        init=options.init,
    )
    return result, points


def _per_frame(model, points: np.ndarray, observed: np.ndarray, options: TaskOptions, seed: int):
    return fit_per_frame(
        model.body,
        Observations(list(points), observed),
        iterations=options.per_frame_iterations,
        choose_after=min(40, options.per_frame_iterations // 2),
        seed=seed,
    )


def temporal_completion(
    model,
    stage: int,
    dataset,
    options: TaskOptions,
    noise_mm: float = 0.0,
    with_baselines: bool = True,
    task: str = "temporal_completion",
) -> dict:
    """15 stored random frames of 30 observed; scored on the 15 others. H4D fitting with the
    frame mask, the feed-forward encoder (nearest observed frame in each gap), and the
    per-frame fit slerped between observed frames."""
    masks = observation_masks(dataset, "temporal_completion")
    rows: dict[str, list] = {"H4D fitting": [], "H4D feed-forward": [], "per-frame fit + slerp": []}
    label = "completion" if task == "temporal_completion" else f"noise σ={noise_mm:g}mm"
    for index in _bar(_range(dataset, task, options), label, options):
        item, observed = dataset[index], masks[index]
        hidden = np.flatnonzero(~observed)
        truth = (item["vertices_naked"], item["keypoints"])
        result, points = fit_window(model, stage, item, observed, options, index, noise_mm)
        rows["H4D fitting"].append(body_scores(result.vertices_naked, result.keypoints, *truth, hidden))
        if not with_baselines:
            continue
        ff = result.feed_forward or reconstruct_window(  # (a fit from a random start has none)
            model,
            list(points),
            observed,
            stage,
            n_points=options.n_points,
            seed=index,
            known_translation=np.zeros((30, 3)),
        )
        rows["H4D feed-forward"].append(body_scores(ff.vertices_naked, ff.keypoints, *truth, hidden))
        per_frame = _per_frame(model, points, observed, options, index)
        poses = interpolate_poses(per_frame.poses, observed)
        betas = np.repeat(np.nanmean(per_frame.betas, 0, keepdims=True), 30, 0)
        rows["per-frame fit + slerp"].append(body_scores(*_body(model, betas, poses), *truth, hidden))
    return {k: mean_scores(v) for k, v in rows.items() if v}


def future_prediction(model, stage: int, dataset, options: TaskOptions) -> dict:
    """Frames 0-19 observed, 20-29 scored (plus the prediction's own acceleration). H4D
    fitting, and constant-velocity extrapolation of the per-frame fit."""
    observed = observation_masks(dataset, "future_prediction")[0]
    future = np.flatnonzero(~observed)
    rows: dict[str, list] = {"H4D fitting": [], "per-frame fit + constant velocity": []}
    from h4d.eval.metrics import acceleration_mm

    for index in _bar(_range(dataset, "future_prediction", options), "prediction", options):
        item = dataset[index]
        truth = (item["vertices_naked"], item["keypoints"])
        result, points = fit_window(model, stage, item, observed, options, index)
        row = body_scores(result.vertices_naked, result.keypoints, *truth, future)
        row["accel_mm"] = float(acceleration_mm(torch.as_tensor(result.keypoints[None, PREDICTION_OBSERVED - 2 :])))
        rows["H4D fitting"].append(row)
        per_frame = _per_frame(model, points, observed, options, index)
        poses = extrapolate_poses(per_frame.poses, PREDICTION_OBSERVED - 1, 30)
        betas = np.repeat(np.nanmean(per_frame.betas, 0, keepdims=True), 30, 0)
        naked, keypoints = _body(model, betas, poses)
        row = body_scores(naked, keypoints, *truth, future)
        row["accel_mm"] = float(acceleration_mm(torch.as_tensor(keypoints[None, PREDICTION_OBSERVED - 2 :])))
        rows["per-frame fit + constant velocity"].append(row)
    return {k: mean_scores(v) for k, v in rows.items()}


def novel_fitting(model, stage: int, dataset, options: TaskOptions) -> dict:
    """Every window of the set, all frames observed, auto-decoding; scored as recovery,
    beside the feed-forward encoder and the per-frame fit."""
    rows: dict[str, list] = {"H4D fitting": [], "H4D feed-forward": [], "per-frame fit": []}
    observed = np.ones(30, bool)
    for index in _bar(_range(dataset, "novel_motions", options), "fitting", options):
        item = dataset[index]
        truth = (item["vertices_naked"], item["keypoints"])
        result, points = fit_window(model, stage, item, observed, options, index)
        rows["H4D fitting"].append(body_scores(result.vertices_naked, result.keypoints, *truth))
        ff = result.feed_forward or reconstruct_window(  # (a fit from a random start has none)
            model,
            list(points),
            observed,
            stage,
            n_points=options.n_points,
            seed=index,
            known_translation=np.zeros((30, 3)),
        )
        rows["H4D feed-forward"].append(body_scores(ff.vertices_naked, ff.keypoints, *truth))
        per_frame = _per_frame(model, points, observed, options, index)
        rows["per-frame fit"].append(body_scores(*_body(model, per_frame.betas, per_frame.poses), *truth))
    return {k: mean_scores(v) for k, v in rows.items()}


def depth_points(vertices: np.ndarray, faces: np.ndarray, size: int = 512) -> list[np.ndarray]:
    """PROTOCOL.md's spatial-completion input: one depth image per frame of (T, V, 3)
    meshes from the orbiting camera, back-projected to points."""
    from h4d.geometry.depth import back_project, orbit_cameras, render_depth

    cameras = orbit_cameras(vertices, size=size)
    return [back_project(render_depth(v, faces, c), c) for v, c in zip(vertices, cameras)]


def spatial_completion(model, stage: int, dataset, options: TaskOptions) -> dict:
    """One depth image per frame (512², 60°, 2.5 m, one orbit over the window), back-projected;
    the full clothed mesh recovered by fitting with the one-directional observed -> surface
    term, and by the feed-forward encoder on the partial points. Scored: IoU / Chamfer of the
    clothed mesh (surface_frames per window) and the naked body."""
    faces = model.body.faces.numpy()
    frames = surface_frames(options)
    rows: dict[str, dict[str, list]] = {
        "H4D fitting (depth)": {"surface": [], "body": []},
        "H4D feed-forward (depth)": {"surface": [], "body": []},
    }
    observed = np.ones(30, bool)
    for index in _bar(_range(dataset, "spatial_completion", options), "spatial completion", options):
        item = dataset[index]
        true_clothed = item["vertices_clothed"].numpy()
        points = depth_points(true_clothed, faces, options.depth_size)
        fit = options.fit or FitConfig()
        fitted = reconstruct_window(
            model,
            points,
            observed,
            stage,
            refine=fit,
            partial=True,
            n_points=options.n_points,
            seed=index,
            known_translation=np.zeros((30, 3)),
            init=options.init,
        )
        ff = fitted.feed_forward or reconstruct_window(
            model, points, observed, stage, n_points=options.n_points, seed=index, known_translation=np.zeros((30, 3))
        )
        for name, result in (("H4D fitting (depth)", fitted), ("H4D feed-forward (depth)", ff)):
            scores = [
                surface_scores(
                    result.vertices_clothed[t],
                    faces,
                    true_clothed[t],
                    faces,
                    options.surface_points,
                    seed=index * 31 + t,
                )
                for t in frames
            ]
            rows[name]["surface"].append({k: float(np.mean([s[k] for s in scores])) for k in scores[0]})
            rows[name]["body"].append(
                body_scores(result.vertices_naked, result.keypoints, item["vertices_naked"], item["keypoints"])
            )
    return {
        name: {**mean_scores(r["body"]), **{k: v for k, v in mean_scores(r["surface"]).items() if k != "windows"}}
        for name, r in rows.items()
    }


def long_sequences(model, stage: int, dataset, options: TaskOptions, length: int = 90, overlaps=(10, 0)) -> dict:
    """Sequences longer than a window: `length` frames from the clips of the set's windows
    (each window's clip from its start frame, where the clip is long enough; its identity),
    8192 points per frame, reconstructed by overlapping windows (h4d.apps.sequences) with
    each overlap in `overlaps` (0 = windows cut end to end). Scored over all frames, plus the
    seam error: the acceleration error on the frames within 1 of a window boundary (where
    two windows meet) against the other frames."""
    from h4d.apps.reconstruct import reconstruct
    from h4d.apps.sequences import plan_windows
    from h4d.data.fast_sampling import sample_points
    from h4d.eval.metrics import acceleration_error_per_frame_mm

    lengths = np.diff(dataset.clips.frame_offsets)
    count = options.cap("sequences") or 10
    picked, seen = [], set()
    for clip, start, identity in dataset.windows:
        if lengths[clip] >= start + length and clip not in seen:
            picked.append((int(clip), int(start), int(identity)))
            seen.add(int(clip))
        if len(picked) == count:
            break
    rows: dict[str, list] = {f"overlap {o}": [] for o in overlaps}
    for clip, start, identity in _bar(picked, "long sequences", options):
        poses, _ = dataset.clips.window(clip, start, length)
        poses = torch.from_numpy(np.ascontiguousarray(poses, dtype=np.float32))
        betas = torch.as_tensor(dataset.identities.betas[identity])
        meshes = pose_window(
            model.body,
            dataset.pose_offsets_fn,
            identity,
            betas,
            torch.as_tensor(dataset.identities.offsets[identity]),
            poses,
        )
        points = sample_points(meshes["vertices_clothed"], model.body.faces, 8192, torch.Generator().manual_seed(clip))
        for overlap in overlaps:
            rec = reconstruct(
                model,
                list(points.numpy()),
                stage=stage,
                overlap=overlap,
                n_points=options.n_points,
                seed=clip,
                known_translation=np.zeros((length, 3)),
                progress=False,
            )
            row = body_scores(rec.vertices_naked, rec.keypoints, meshes["vertices_naked"], meshes["keypoints"])
            starts = plan_windows(length, model.config.num_frames, overlap)
            boundaries = sorted({s for s in starts[1:]} | {s + model.config.num_frames - 1 for s in starts[:-1]})
            centre = np.arange(1, length - 1)  # second differences exist for frames 1 .. T-2
            near = np.zeros(len(centre), bool)
            for b in boundaries:
                near |= np.abs(centre - b) <= 1
            per_frame = acceleration_error_per_frame_mm(
                torch.as_tensor(rec.keypoints, dtype=torch.float64)[None], meshes["keypoints"].double()[None]
            )[0]
            row["seam_accel_error_mm"] = float(per_frame[torch.as_tensor(near)].mean())
            row["other_accel_error_mm"] = float(per_frame[torch.as_tensor(~near)].mean())
            rows[f"overlap {overlap}"].append(row)
    return {k: mean_scores(v) for k, v in rows.items()}


# (label, cameras, room, handheld): the recordings scored by the captures task, beside the clean points
CAPTURE_SETUPS = (
    ("4 cameras, room", 4, True, False),
    ("2 cameras, room", 2, True, False),
    ("1 camera, room", 1, True, False),
    ("1 handheld camera, room", 1, True, True),
    ("4 cameras, no room", 4, False, False),
)
CAPTURE_WINDOWS = 4  # the task's default window count (each window is rendered 4 times: minutes)


def record_and_segment(
    world_vertices: np.ndarray,
    faces: np.ndarray,
    setup: tuple,
    sensor: str = "azure-nfov",
    scale: float = 1.0,
    seed: int = 0,
):
    """One window's (T, V, 3) clothed world meshes recorded as the captures task records them
    (`setup`: a CAPTURE_SETUPS row, seeded) and segmented: the Capture, its per-frame points and
    their flat pixel ids (`capture_points`), the Segmentation, and the seconds per frame of the
    back-projection and the segmentation."""
    import time

    from h4d.data.captures import CaptureConfig, capture_points, render_recording
    from h4d.geometry.segment import segment_person

    _, views, room, handheld = setup
    config = CaptureConfig(views=views, sensor=sensor, room=room, size_scale=scale, handheld=handheld)
    capture = render_recording(world_vertices, faces, config, seed=seed)
    start = time.perf_counter()
    points, pixels = capture_points(capture)
    segmentation = segment_person(points, views=capture.views())  # handheld: per-frame poses
    return capture, points, pixels, segmentation, (time.perf_counter() - start) / len(points)


def captures(model, stage: int, dataset, options: TaskOptions, sensor: str = "azure-nfov") -> dict:
    """The stored windows rendered as depth recordings (`h4d.data.captures`: a room, 1-4
    cameras, sensor noise, flying pixels), the person segmented (`h4d.geometry.segment`) and
    reconstructed feed-forward in the world (translation estimated), beside the same windows'
    clean stored points placed in the world the same way. Scores: the segmentation's
    person-point precision and recall against the rendered masks, its seconds per frame,
    PVE / MPJPE / PA-MPJPE / acceleration and the clothed surface's IoU (`surface_frames`
    per window) of the feed-forward reconstruction, and the same of the fit from it
    (`options.capture_fit`, the fast fit by default; `fit_*`)."""
    from h4d.apps.reconstruct import reconstruct
    from h4d.data.captures import segmentation_scores

    faces = model.body.faces.numpy()
    fit = options.capture_fit or FitConfig.fast()
    surface_at = surface_frames(options)
    count = options.cap("captures") or CAPTURE_WINDOWS
    windows = range(min(count, len(dataset)))
    setups = [s for s in CAPTURE_SETUPS if not options.capture_setups or s[0] in options.capture_setups]
    rows: dict[str, list] = {"clean points": []} | {label: [] for label, *_ in setups}
    for index in _bar(windows, "captures", options):
        item = dataset[index]
        trans = item["trans"].numpy()[:, None]
        world = item["vertices_clothed"].numpy() + trans
        truth = (item["vertices_naked"].numpy() + trans, item["keypoints"].numpy() + trans)
        clean = [p + t for p, t in zip(item["points"].numpy(), trans)]

        def scored(frames: list, partial: bool, viewpoints: np.ndarray | None = None) -> dict:
            """Feed-forward and fitted reconstruction of the window's world frames (recorded by
            depth cameras at `viewpoints` (T, C, 3), if given)."""
            row = {}
            common = dict(stage=stage, partial=partial, n_points=options.n_points, seed=index, progress=False)
            fitted = reconstruct(model, frames, refine=fit, viewpoints=viewpoints, **common)
            if fitted.feed_forward is None:  # a fit from a random start: encode on its own
                fitted.feed_forward = reconstruct(model, frames, viewpoints=viewpoints, **common)
            for prefix, rec in (("", fitted.feed_forward), ("fit_", fitted)):
                scores = body_scores(rec.vertices_naked, rec.keypoints, *truth)
                scores["iou"] = float(
                    np.mean(
                        [
                            surface_scores(
                                rec.vertices_clothed[t], faces, world[t], faces, options.surface_points, index * 31 + t
                            )["iou"]
                            for t in surface_at
                        ]
                    )
                )
                row |= {prefix + k: v for k, v in scores.items()}
            return row

        rows["clean points"].append(scored(clean, partial=False))
        for setup in setups:
            capture, points, pixels, segmentation, seconds = record_and_segment(
                world, faces, setup, sensor, options.capture_scale, seed=index
            )
            found = [p[m] for p, m in zip(points, segmentation.masks)]
            row = {**segmentation_scores(capture, pixels, segmentation.masks), "segment_s_per_frame": seconds}
            if all(len(f) >= 16 for f in found):
                row |= scored(found, partial=True, viewpoints=capture.viewpoints())
            rows[setup[0]].append(row)
    return {name: _mean_rows(r) for name, r in rows.items()}


def _mean_rows(rows: list[dict]) -> dict:
    """Means over windows of every score a row has (a window without a person has no body scores)."""
    keys = sorted({k for r in rows for k in r})
    out = {k: float(np.mean([r[k] for r in rows if k in r])) for k in keys}
    out["windows"] = len(rows)
    out["reconstructed_windows"] = sum("pve_mm" in r for r in rows)
    return out
