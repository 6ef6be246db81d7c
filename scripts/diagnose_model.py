"""Where a trained H4D's recovery error comes from (RESULTS.md "why the first model failed").

For the first windows of a split: the predicted motion code against the LMM projection of
the ground truth (per-component spread and correlation), the frame-0 heading error and the
heading change over the window, MPJPE with parts of the code swapped for the ground
truth's (which part costs what), and the shape code's error as numbers and on the surface.

    python scripts/diagnose_model.py src/h4d/model/assets/h4d-cpu.pt --data out/open4d --split val test \
        -o docs/results/diagnosis.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader, Subset

from h4d.data.dataset import Open4DDataset
from h4d.model.checkpoint import load_trained_model
from h4d.io import write_json_atomic
from h4d.data.dataset import collate
from h4d.body.rotations import matrix_to_axis_angle
from h4d.eval.metrics import heading_error_deg, mpjpe_mm, pa_mpjpe_mm


def _keypoints(model, betas: torch.Tensor, poses: torch.Tensor) -> torch.Tensor:
    b, t = poses.shape[:2]
    out = model.body(betas=betas[:, None].expand(-1, t, -1).reshape(b * t, -1), pose=poses.reshape(b * t, -1))
    return out.keypoints.reshape(b, t, -1, 3)


@torch.no_grad()
def diagnose(model, stage: int, dataset, windows: int, batch_size: int = 10) -> dict:
    count = min(windows, len(dataset)) if windows > 0 else len(dataset)
    loader = DataLoader(Subset(dataset, range(count)), batch_size=batch_size, shuffle=False, collate_fn=collate)
    lmm = model.lmm
    keep: dict[str, list[torch.Tensor]] = {}
    add = lambda k, v: keep.setdefault(k, []).append(v.detach().cpu())  # noqa: E731
    for batch in loader:
        codes, encoded = model.encode_with_frames(batch.points)
        frame_rotations = encoded.frame_rotations
        gt_cp, gt_cm = lmm.project(batch.poses)
        add("c_m", codes.c_m)
        add("c_m_gt", gt_cm)
        add("heading0", heading_error_deg(codes.c_p[:, :3], gt_cp[:, :3]))
        poses_pred = lmm.decode(codes.c_p, codes.c_m)
        turn_pred = heading_error_deg(poses_pred[:, -1, :3], poses_pred[:, 0, :3])
        turn_true = heading_error_deg(batch.poses[:, -1, :3], batch.poses[:, 0, :3])
        add("turn_pred", turn_pred)
        add("turn_true", turn_true)
        gt_kp = batch.keypoints
        for name, c_p, c_m, betas in (
            ("predicted", codes.c_p, codes.c_m, codes.c_s),
            ("true_c_p", gt_cp, codes.c_m, codes.c_s),
            ("true_c_m", codes.c_p, gt_cm, codes.c_s),
            ("true_root", torch.cat([gt_cp[:, :3], codes.c_p[:, 3:]], -1), codes.c_m, codes.c_s),
            ("true_c_p_c_m", gt_cp, gt_cm, codes.c_s),
            ("lmm_ceiling", gt_cp, gt_cm, batch.betas),
        ):
            keypoints = _keypoints(model, betas, lmm.decode(c_p, c_m))
            add(f"mpjpe_{name}", mpjpe_mm(keypoints, gt_kp))
            if name == "predicted":
                add("pa_mpjpe_predicted", pa_mpjpe_mm(keypoints, gt_kp))
        if frame_rotations is not None:
            # the per-frame pose head alone, read as a pose sequence (no LMM): what the
            # per-frame PointNet knows about articulation before the motion GRU summarises it
            b, t = frame_rotations.shape[:2]
            frame_poses = matrix_to_axis_angle(frame_rotations).reshape(b, t, -1)
            frame_keypoints = _keypoints(model, codes.c_s, frame_poses)
            add("mpjpe_frame_head", mpjpe_mm(frame_keypoints, gt_kp))
            add("pa_mpjpe_frame_head", pa_mpjpe_mm(frame_keypoints, gt_kp))
        if stage == 2:
            decoded = model.decode(codes, stage=2, with_clothed=False)
            add("mpjpe_stage2", mpjpe_mm(decoded.keypoints, gt_kp))
        # shape: numbers and the rest-pose surface (m -> mm), against predicting zero
        shapedirs = model.body.shapedirs
        surface = lambda d: torch.einsum("vcs,bs->bvc", shapedirs, d).norm(dim=-1).mean(-1) * 1000.0  # noqa: E731
        add("beta_err", codes.c_s - batch.betas)
        add("beta_true", batch.betas)
        add("shape_pve", surface(codes.c_s - batch.betas))
        add("shape_pve_zero", surface(-batch.betas))
    cat = {k: torch.cat(v) for k, v in keep.items()}
    c_m, c_m_gt = cat["c_m"].double(), cat["c_m_gt"].double()
    first = min(10, c_m.shape[1])
    corr = []
    for k in range(first):
        a, b = c_m[:, k] - c_m[:, k].mean(), c_m_gt[:, k] - c_m_gt[:, k].mean()
        corr.append(float((a * b).sum() / (a.norm() * b.norm()).clamp_min(1e-12)))
    report = {
        "windows": count,
        "c_m_std_predicted_first10": [round(float(x), 3) for x in c_m[:, :first].std(0)],
        "c_m_std_true_first10": [round(float(x), 3) for x in c_m_gt[:, :first].std(0)],
        "c_m_corr_first10": [round(x, 3) for x in corr],
        "c_m_corr_mean_first10": float(np.mean(corr)),
        "heading_error_deg_mean": float(cat["heading0"].mean()),
        "heading_error_deg_median": float(cat["heading0"].median()),
        "heading_change_deg_predicted": float(cat["turn_pred"].mean()),
        "heading_change_deg_true": float(cat["turn_true"].mean()),
        **{k: float(v.mean()) for k, v in cat.items() if k.startswith(("mpjpe_", "pa_mpjpe_"))},
        "beta_rms_error": float(cat["beta_err"].pow(2).mean().sqrt()),
        "beta_rms_true": float(cat["beta_true"].pow(2).mean().sqrt()),
        "shape_pve_mm": float(cat["shape_pve"].mean()),
        "shape_pve_mm_zero_beta": float(cat["shape_pve_zero"].mean()),
    }
    return report


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoint", type=Path)
    parser.add_argument("--data", type=Path, required=True)
    parser.add_argument("--split", nargs="+", default=["val", "test"])
    parser.add_argument("--windows", type=int, default=0, help="first windows of each split (0 = all)")
    parser.add_argument("-o", "--output", type=Path, default=None)
    args = parser.parse_args()
    torch.set_num_threads(1)
    model, stage, payload = load_trained_model(args.checkpoint)
    n_points = payload["config"]["data"]["n_points"]
    result = {"checkpoint": str(args.checkpoint), "stage": stage}
    for split in args.split:
        ds = Open4DDataset(args.data, split, n_points=n_points, body=model.body)
        result[split] = diagnose(model, stage, ds, args.windows)
        print(split, json.dumps(result[split], indent=1))
    if args.output is not None:
        write_json_atomic(args.output, result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
