"""What `h4d run` shows: each application of the paper on one evaluation window, scored
against the ground truth, with pictures, a viewer page and exported meshes (a report a
person looks at, not the benchmark: `h4d eval --tasks all` is that).

    sections = showcase(model, stage, dataset_root, out_dir)   # -> h4d.viz.html_report.Section list

Reconstruction (feed-forward), retargeting (code swap), temporal completion and future
prediction (auto-decoding, the fast protocol), on the first window of each task's stored
evaluation set of `test` (and reconstruction on `novel` too when the set has one); and the first
`test` window as a depth recording with a room (two cameras, half the sensor's image size),
segmented and reconstructed.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from h4d.apps.reconstruct import reconstruct_window
from h4d.data.dataset import Open4DDataset, window_title
from h4d.data.store import load_windows
from h4d.eval.metrics import mpjpe_mm, pve_mm, surface_scores
from h4d.eval.scoring import body_scores
from h4d.eval.tasks import TaskOptions, dataset_tasks, fit_window, observation_masks, retarget_pair
from h4d.fit.autodecode import FitConfig
from h4d.viz.export import export_mesh
from h4d.viz.filmstrip import filmstrip
from h4d.viz.gltf import write_glb_sequence
from h4d.viz.html_report import Section
from h4d.viz.plots import per_frame_errors, vertex_error_map
from h4d.viz.reconstruction import reconstruction_filmstrip
from h4d.viz.show import cloth_colors, facing_yaw
from h4d.viz.viewer import Layer, Sequence, write_viewer

SURFACE_FRAMES = (0, 15, 29)
SURFACE_POINTS = 30_000


def showcase(
    model,
    stage: int,
    dataset_root: str | Path,
    out_dir: str | Path,
    fit: FitConfig | None = None,
    n_points: int = 1024,
    progress: bool = True,
) -> list[Section]:
    out_dir = Path(out_dir)
    fit = fit or FitConfig.fast()
    test = Open4DDataset(dataset_root, "test", n_points=None, body=model.body)
    steps = [("reconstruction", lambda: _reconstruction(model, stage, test, out_dir, n_points))]
    novel = _split(dataset_root, "novel", model)
    if novel is not None and len(novel):
        steps.append(("reconstruction (novel)", lambda: _reconstruction(model, stage, novel, out_dir, n_points)))
    steps += [
        ("retargeting", lambda: _retargeting(model, stage, test, out_dir, n_points)),
        ("temporal completion", lambda: _completion(model, stage, test, out_dir, fit, n_points)),
        ("future prediction", lambda: _prediction(model, stage, test, out_dir, fit, n_points)),
        ("depth recording", lambda: _capture(model, stage, test, out_dir, n_points)),
    ]
    sections = []
    bar = tqdm(steps, desc="report", unit="step", disable=not progress)
    for name, step in bar:
        bar.set_description(f"report: {name}")
        sections.append(step())
    return sections


def _split(root, split: str, model) -> Open4DDataset | None:
    from h4d.errors import H4DError

    try:
        return Open4DDataset(root, split, n_points=None, body=model.body)
    except H4DError:  # a dataset without that split (the embedded default has no novel set)
        return None


def per_frame_scores(naked, keypoints, true_naked, true_keypoints) -> dict[str, np.ndarray]:
    """PVE and MPJPE per frame (T,) in mm, the metrics of REFERENCE.md frame by frame."""
    as_frames = lambda x: torch.as_tensor(np.asarray(x), dtype=torch.float64)[:, None]  # noqa: E731  (T, 1, ., 3)
    return {
        "PVE": pve_mm(as_frames(naked), as_frames(true_naked)).numpy(),
        "MPJPE": mpjpe_mm(as_frames(keypoints), as_frames(true_keypoints)).numpy(),
    }


def _window_viewer(
    out: Path,
    title: str,
    item: dict,
    predicted_clothed,
    predicted_naked,
    faces,
    truth_clothed=None,
    truth_naked=None,
    points=None,
) -> Path:
    truth_clothed = item["vertices_clothed"].numpy() if truth_clothed is None else truth_clothed
    truth_naked = item["vertices_naked"].numpy() if truth_naked is None else truth_naked
    errors = np.linalg.norm(predicted_naked - truth_naked, axis=-1)
    h4d_layers = [
        Layer("clothed", "mesh", predicted_clothed, faces),
        Layer("naked", "mesh", predicted_naked, faces, errors=errors),
    ]
    if points is not None:
        h4d_layers.insert(0, Layer("input", "points", points))
    return write_viewer(
        out,
        [
            Sequence(f"H4D: {title}", h4d_layers),
            Sequence(
                "ground truth",
                [
                    Layer("clothed", "mesh", truth_clothed, faces, colour="#a8a8a8"),
                    Layer("naked", "mesh", truth_naked, faces, colour="#9aa0a6"),
                ],
            ),
        ],
        title=title,
    )


def _reconstruction(model, stage: int, dataset, out_dir: Path, n_points: int) -> Section:
    index = dataset_tasks(dataset).get("reconstruction", [0])[0]
    item = dataset[index]
    name = f"reconstruction_{dataset.split}"
    title = window_title(item, dataset.split, index)
    started = time.perf_counter()
    result = reconstruct_window(
        model,
        list(item["points"].numpy()),
        np.ones(30, bool),
        stage,
        n_points=n_points,
        seed=index,
        known_translation=np.zeros((30, 3)),
    )
    seconds = time.perf_counter() - started
    faces = model.body.faces.numpy()
    scores = body_scores(result.vertices_naked, result.keypoints, item["vertices_naked"], item["keypoints"])
    surface = [
        surface_scores(
            result.vertices_clothed[t], faces, item["vertices_clothed"][t].numpy(), faces, SURFACE_POINTS, seed=t
        )
        for t in SURFACE_FRAMES
    ]
    scores.update({k: float(np.mean([s[k] for s in surface])) for k in ("iou", "chamfer_l1_mm")}, seconds=seconds)
    offsets = result.vertices_clothed - result.vertices_naked
    strip = reconstruction_filmstrip(
        item,
        {"vertices_clothed": result.vertices_clothed, "vertices_naked": result.vertices_naked, "offsets": offsets},
        faces,
        out_dir / f"{name}.png",
        title,
    )
    curves = per_frame_scores(result.vertices_naked, result.keypoints, item["vertices_naked"], item["keypoints"])
    curve = per_frame_errors(curves, out_dir / f"{name}_errors.png", f"{title}: error per frame")
    worst = int(np.argmax(curves["PVE"]))
    errors = np.linalg.norm(result.vertices_naked[worst] - item["vertices_naked"][worst].numpy(), axis=-1)
    heat = vertex_error_map(
        result.vertices_naked[worst],
        faces,
        errors,
        out_dir / f"{name}_vertex_errors.png",
        facing_yaw(item["poses"][0, :3].numpy()),
        f"naked body, frame {worst} (the worst)",
    )
    viewer = _window_viewer(
        out_dir / "viewer" / f"{name}.html",
        title,
        item,
        result.vertices_clothed,
        result.vertices_naked,
        faces,
        points=list(item["points"].numpy()),
    )
    glb = write_glb_sequence(out_dir / "meshes" / f"{name}_clothed.glb", result.vertices_clothed, faces)
    for t in (0, 29):
        export_mesh(out_dir / "meshes" / f"{name}_clothed_{t:02d}.obj", result.vertices_clothed[t], faces)
    return Section(
        f"4D reconstruction ({dataset.split})",
        f"{title}: the point clouds of 30 frames encoded into H4D's codes and decoded (feed-forward, "
        f"{seconds:.1f} s). Body scores against the true naked body, IoU / Chamfer of the clothed surface "
        f"on frames {', '.join(map(str, SURFACE_FRAMES))}.",
        {"H4D feed-forward": scores},
        [strip, curve, heat],
        {
            "open in the viewer": viewer,
            "animated glTF (clothed)": glb,
            "OBJ frame 0": out_dir / "meshes" / f"{name}_clothed_00.obj",
        },
    )


def _capture(model, stage: int, dataset, out_dir: Path, n_points: int) -> Section:
    from h4d.apps.reconstruct import reconstruct
    from h4d.data.captures import CaptureConfig, capture_points, render_recording, segmentation_scores
    from h4d.geometry.segment import segment_person
    from h4d.viz.sequence import sequence_filmstrip

    index = 0
    item = dataset[index]
    title = window_title(item, dataset.split, index)
    trans = item["trans"].numpy()[:, None]
    faces = model.body.faces.numpy()
    config = CaptureConfig(views=2, size_scale=0.5)
    capture = render_recording(item["vertices_clothed"].numpy() + trans, faces, config, seed=index)
    started = time.perf_counter()
    points, pixels = capture_points(capture)
    segmentation = segment_person(points)
    kept = [p[m] for p, m in zip(points, segmentation.masks)]
    result = reconstruct(
        model,
        kept,
        stage=stage,
        partial=True,
        n_points=n_points,
        seed=index,
        progress=False,
        viewpoints=capture.viewpoints(),
    )
    seconds = time.perf_counter() - started
    true_naked, true_keypoints = item["vertices_naked"].numpy() + trans, item["keypoints"].numpy() + trans
    scores = {
        **segmentation_scores(capture, pixels, segmentation.masks),
        **body_scores(result.vertices_naked, result.keypoints, true_naked, true_keypoints),
        "seconds": seconds,
    }
    strip = sequence_filmstrip(
        kept,
        result.vertices_clothed,
        result.vertices_naked,
        faces,
        result.poses[0, :3],
        out_dir / "capture_test.png",
        title=f"{title}: the points kept from a 2-camera recording, and the reconstruction",
    )
    viewer = _window_viewer(
        out_dir / "viewer" / "capture_test.html",
        title,
        item,
        result.vertices_clothed,
        result.vertices_naked,
        faces,
        truth_clothed=item["vertices_clothed"].numpy() + trans,
        truth_naked=true_naked,
        points=kept,
    )
    width, height = capture.cameras[0].width, capture.cameras[0].height
    return Section(
        "Depth recording with a room",
        f"{title} rendered as two depth cameras' recording ({width} x {height}, a floor, walls and boxes, "
        f"sensor noise, flying pixels): {sum(len(p) for p in points) // len(points):,} back-projected points per "
        f"frame, the room removed and the person kept (precision / recall of the person's points against the "
        f"rendering's masks), then reconstructed in the world ({seconds:.1f} s for segmentation and "
        "reconstruction). `h4d reconstruct CAPTURE --depth` does the same on a recording.",
        {"H4D feed-forward from the recording": scores},
        [strip],
        {"open in the viewer": viewer},
    )


def _retargeting(model, stage: int, dataset, out_dir: Path, n_points: int) -> Section:
    a, b = (int(i) for i in load_windows(dataset.root)[f"{dataset.split}.retarget_pairs"][0])
    item_a, item_b = dataset[a], dataset[b]
    row, clothed, naked, keypoints, truth = retarget_pair(model, stage, dataset, a, b, n_points)
    faces = model.body.faces.numpy()
    frames = np.linspace(0, 29, 6).round().astype(int)
    yaw = facing_yaw(item_b["poses"][0, :3].numpy())
    truth_offsets = (truth["vertices_clothed"] - truth["vertices_naked"]).numpy()
    rows = [
        [("points", item_a["points"][0].numpy())] + [("points", item_b["points"][t].numpy()) for t in frames[1:]],
        [("mesh", clothed[t], faces, cloth_colors(clothed[t] - naked[t], faces)) for t in frames],
        [("mesh", truth["vertices_clothed"][t].numpy(), faces, cloth_colors(truth_offsets[t], faces)) for t in frames],
    ]
    strip = filmstrip(
        rows,
        out_dir / "retargeting.png",
        row_titles=["identity | motion input", "H4D", "truth"],
        col_titles=["identity (window %d)" % a] + [f"motion t={t}" for t in frames[1:]],
        yaw_deg=yaw,
    )
    curves = per_frame_scores(naked, keypoints, truth["vertices_naked"], truth["keypoints"])
    curve = per_frame_errors(curves, out_dir / "retargeting_errors.png", "retargeting: error per frame")
    viewer = _window_viewer(
        out_dir / "viewer" / "retargeting.html",
        "retargeting",
        item_b,
        clothed,
        naked,
        faces,
        truth["vertices_clothed"].numpy(),
        truth["vertices_naked"].numpy(),
    )
    return Section(
        "Motion retargeting",
        f"The body and outfit of {window_title(item_a, dataset.split, a)} moving as "
        f"{window_title(item_b, dataset.split, b)} (the paper's code swap: the identity's c_s and c_a for "
        "Shape-Comp, the motion's c_p, c_m, c_a). Truth: the identity's body and clothing posed with the "
        "motion's poses.",
        {"H4D (code swap)": row},
        [strip, curve],
        {"open in the viewer": viewer},
    )


def _fitted(model, stage: int, dataset, index: int, observed: np.ndarray, fit: FitConfig, n_points: int):
    """The benchmark's fit of one window (encoder start), timed."""
    item = dataset[index]
    started = time.perf_counter()
    options = TaskOptions(fit=fit, init="encoder", n_points=n_points)
    result, _ = fit_window(model, stage, item, observed, options, index)
    return item, result, time.perf_counter() - started


def _completion(model, stage: int, dataset, out_dir: Path, fit: FitConfig, n_points: int) -> Section:
    index = dataset_tasks(dataset)["temporal_completion"][0]
    observed = observation_masks(dataset, "temporal_completion")[index]
    return _fitting_section(
        model,
        stage,
        dataset,
        index,
        observed,
        fit,
        n_points,
        out_dir,
        "temporal_completion",
        "Temporal completion",
        f"{observed.sum()} of 30 frames observed (the stored mask); H4D's codes fitted to them "
        "(auto-decoding, fast protocol) and every frame decoded; scored on the unobserved frames.",
    )


def _prediction(model, stage: int, dataset, out_dir: Path, fit: FitConfig, n_points: int) -> Section:
    index = dataset_tasks(dataset)["future_prediction"][0]
    observed = observation_masks(dataset, "future_prediction")[index]
    return _fitting_section(
        model,
        stage,
        dataset,
        index,
        observed,
        fit,
        n_points,
        out_dir,
        "future_prediction",
        "Future prediction",
        "Frames 0-19 observed, the codes fitted to them, frames 20-29 predicted by decoding; scored on frames 20-29.",
    )


def _fitting_section(
    model, stage, dataset, index, observed, fit, n_points, out_dir: Path, name: str, heading: str, text: str
) -> Section:
    item, result, seconds = _fitted(model, stage, dataset, index, observed, fit, n_points)
    hidden = np.flatnonzero(~observed)
    scores = body_scores(result.vertices_naked, result.keypoints, item["vertices_naked"], item["keypoints"], hidden)
    scores["seconds"] = seconds
    faces = model.body.faces.numpy()
    frames = np.linspace(0, 29, 6).round().astype(int)
    offsets = result.vertices_clothed - result.vertices_naked
    rows = [
        [("points", item["points"][t].numpy() if observed[t] else np.zeros((1, 3))) for t in frames],
        [("mesh", result.vertices_clothed[t], faces, cloth_colors(offsets[t], faces)) for t in frames],
        [
            ("mesh", item["vertices_clothed"][t].numpy(), faces, cloth_colors(item["offsets"][t].numpy(), faces))
            for t in frames
        ],
    ]
    cols = [f"t={t}" + ("" if observed[t] else " (not observed)") for t in frames]
    title = window_title(item, dataset.split, index)
    strip = filmstrip(
        rows,
        out_dir / f"{name}.png",
        row_titles=["input", "H4D", "truth"],
        col_titles=cols,
        yaw_deg=facing_yaw(item["poses"][0, :3].numpy()),
    )
    curves = per_frame_scores(result.vertices_naked, result.keypoints, item["vertices_naked"], item["keypoints"])
    curve = per_frame_errors(curves, out_dir / f"{name}_errors.png", f"{title}: error per frame", unobserved=~observed)
    shown = [p if seen else np.zeros((0, 3)) for p, seen in zip(item["points"].numpy(), observed)]
    viewer = _window_viewer(
        out_dir / "viewer" / f"{name}.html",
        heading,
        item,
        result.vertices_clothed,
        result.vertices_naked,
        faces,
        points=shown,
    )
    return Section(
        heading,
        f"{title}. {text} ({seconds:.0f} s)",
        {"H4D fitting": scores},
        [strip, curve],
        {"open in the viewer": viewer},
    )
