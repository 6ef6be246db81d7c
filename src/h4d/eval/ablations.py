"""The ablation table of PROTOCOL.md ("Baselines and ablations"): checkpoints that differ from
the full model in one switch of the model config, each scored the same way on one split.

Per checkpoint: feed-forward recovery of the naked body (every window of the split, as
`h4d eval recovery`), the clothed surface of the feed-forward reconstruction (IoU, Chamfer
and the clothed-vertex error; the reconstruction windows) and, where asked, noise robustness
by auto-decoding (the noise windows with Gaussian noise on the points: Fig. 6's study).

    table = ablation_study({"runs/full/best.pt": model_a, ...}, data, "test", options)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from h4d.apps.reconstruct import reconstruct_window
from h4d.data.dataset import Open4DDataset
from h4d.eval import tasks as T
from h4d.eval.metrics import surface_scores
from h4d.eval.recovery import evaluate_model, evenly_spaced_frames
from h4d.eval.scoring import mean_scores

# (config field, value that switches the component off, the paper's row name)
SWITCHES = (("use_lmm", False, "−LMM"), ("use_motion_comp", False, "−Motion c_a"),
            ("temporal_encoder", "pointnet", "−GRU Enc."), ("use_shape_comp", False, "−Shape c_a"),
            ("shape_comp_gru", False, "per-frame offset decoder"))


def ablation_name(config) -> str:
    """The row name of a model config (h4d.model.config.H4DConfig): the switches it turns off,
    or "H4D (full)"."""
    names = [label for key, off, label in SWITCHES if getattr(config, key) == off
             and not (key == "shape_comp_gru" and not config.use_shape_comp)]  # no decoder: no decoder type
    return ", ".join(names) if names else "H4D (full)"


def clothed_surface(model, stage: int, dataset, options: T.TaskOptions) -> dict:
    """Feed-forward clothed mesh against the true one on the reconstruction windows (true
    translation removed): IoU and Chamfer on `options.surface_frames` frames per window, the
    clothed-vertex error (same topology) on all frames. Without Shape-Comp the clothed mesh
    is the naked body."""
    faces = model.body.faces.numpy()
    frames = evenly_spaced_frames(30, options.surface_frames)
    frames = range(30) if frames is None else frames.tolist()
    rows = []
    for index in T._bar(T._range(dataset, "reconstruction", options), "surface", options):
        item = dataset[index]
        result = reconstruct_window(model, list(item["points"].numpy()), np.ones(30, bool), stage,
                                    n_points=options.n_points, seed=index, known_translation=np.zeros((30, 3)))
        truth = item["vertices_clothed"].numpy()
        scores = [surface_scores(result.vertices_clothed[t], faces, truth[t], faces, options.surface_points,
                                 seed=index * 31 + t) for t in frames]
        row = {k: float(np.mean([s[k] for s in scores])) for k in scores[0]}
        row["clothed_vertex_error_mm"] = float(np.linalg.norm(result.vertices_clothed - truth, axis=-1).mean() * 1000.0)
        rows.append(row)
    return mean_scores(rows)


def ablation_study(models: dict[str, tuple], data: str | Path, split: str, options: T.TaskOptions,
                   noise_levels: tuple[float, ...] = (), pose_offsets_fn=None) -> dict:
    """models: checkpoint path -> (model, stage); `pose_offsets_fn` reads a dataset built with
    a clothing pose term other than h4d's (Open4DDataset). Returns {"split", "rows": {checkpoint:
    {"name", "stage", "recovery", "surface", "noise": {σ: scores}}}}."""
    rows = {}
    for path, (model, stage) in models.items():
        model.eval()
        n_points = options.n_points
        recovery_set = Open4DDataset(data, split, n_points=n_points, body=model.body, pose_offsets_fn=pose_offsets_fn)
        stored = Open4DDataset(data, split, n_points=None, body=model.body, pose_offsets_fn=pose_offsets_fn)
        cap = options.task_windows.get("recovery", options.recovery_windows or options.windows or 0)
        with torch.no_grad():
            recovery = evaluate_model(model, stage, recovery_set, cap, offset_frames=evenly_spaced_frames(30, 4),
                                      progress=options.progress)
        row = {"name": ablation_name(model.config), "stage": stage, "recovery": recovery,
               "surface": clothed_surface(model, stage, stored, options)}
        if noise_levels:
            row["noise"] = {f"{sigma:g}": T.temporal_completion(model, stage, stored, options, noise_mm=float(sigma),
                                                                 with_baselines=False, task="noise_robustness")["H4D fitting"]
                            for sigma in noise_levels}
        rows[str(path)] = row
    return {"split": split, "rows": rows}
