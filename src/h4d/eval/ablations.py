"""The ablation table of PROTOCOL.md ("Baselines and ablations"): checkpoints that differ from
the full model in one switch of the model config, each scored the same way on one split.

Per checkpoint: feed-forward recovery of the naked body (every window of the split, as
`h4d eval recovery`), the clothed surface of the feed-forward reconstruction (IoU, Chamfer
and the clothed-vertex error; the reconstruction windows) and, with `noise_levels`, noise
robustness by auto-decoding (the noise windows with Gaussian noise on the points: Fig. 6's study).

    table = ablation_study({"runs/full/best.pt": model_a, ...}, data, "test", options)
"""

from __future__ import annotations

from pathlib import Path

from h4d.data.dataset import Open4DDataset
from h4d.errors import InputError
from h4d.eval import tasks as T
from h4d.eval.recovery import evaluate_model, evenly_spaced_frames
from h4d.eval.scoring import mean_scores

# (config field, value that switches the component off, the paper's row name)
SWITCHES = (
    ("use_lmm", False, "−LMM"),
    ("use_motion_comp", False, "−Motion c_a"),
    ("temporal_encoder", "pointnet", "−GRU Enc."),
    ("use_shape_comp", False, "−Shape c_a"),
    ("shape_comp_gru", False, "per-frame offset decoder"),
)


def ablation_name(config) -> str:
    """The row name of a model config (h4d.model.config.H4DConfig): the switches it turns off,
    or "H4D (full)"."""
    names = [
        label
        for key, off, label in SWITCHES
        if getattr(config, key) == off and not (key == "shape_comp_gru" and not config.use_shape_comp)
    ]  # no decoder: no decoder type
    return ", ".join(names) if names else "H4D (full)"


def clothed_surface(model, stage: int, dataset, options: T.TaskOptions) -> dict:
    """The feed-forward clothed surface on the reconstruction windows, as the benchmark's
    reconstruction task scores it (`h4d.eval.tasks.true_centring_surface`)."""
    return mean_scores(
        [
            T.true_centring_surface(model, stage, dataset[index], index, options)[1]
            for index in T._bar(T._range(dataset, "reconstruction", options), "surface", options)
        ]
    )


def ablation_study(
    models: dict[str, tuple],
    data: str | Path,
    split: str,
    options: T.TaskOptions,
    noise_levels: tuple[float, ...] = (),
    pose_offsets_fn=None,
) -> dict:
    """models: checkpoint path -> (model, stage), all on one body; `pose_offsets_fn` reads a
    dataset built with a clothing pose term other than h4d's (Open4DDataset). Returns
    {"split", "rows": {checkpoint: {"name", "stage", "recovery", "surface", "noise": {σ: scores}}}}."""
    bodies = {model.body.fingerprint for model, _ in models.values()}
    if len(bodies) > 1:
        raise InputError(f"the ablation table compares models of one body; these have {len(bodies)}")
    body = next(iter(models.values()))[0].body
    # read once for every row: the split's windows at the encoder's point count, and the stored clouds
    recovery_set = Open4DDataset(data, split, n_points=options.n_points, body=body, pose_offsets_fn=pose_offsets_fn)
    stored = Open4DDataset(data, split, n_points=None, body=body, pose_offsets_fn=pose_offsets_fn)
    rows = {}
    for path, (model, stage) in models.items():
        model.eval()
        recovery = evaluate_model(
            model,
            stage,
            recovery_set,
            options.recovery_cap(),
            offset_frames=evenly_spaced_frames(30, 4),
            progress=options.progress,
        )
        row = {
            "name": ablation_name(model.config),
            "stage": stage,
            "recovery": recovery,
            "surface": clothed_surface(model, stage, stored, options),
        }
        if noise_levels:
            row["noise"] = {
                f"{sigma:g}": T.temporal_completion(
                    model, stage, stored, options, noise_mm=float(sigma), with_baselines=False, task="noise_robustness"
                )["H4D fitting"]
                for sigma in noise_levels
            }
        rows[str(path)] = row
    return {"split": split, "rows": rows}
