"""Fit the Linear Motion Model on the CMU training trials and report its size and error.

    python benchmarks/bench_model_lmm_cmu.py --data ../shared/data --out runs/lmm

Training windows follow PROTOCOL.md (30 frames at 30 fps, every start after frame 15,
stride 1, `train` trials). Prints the number of components per PCA (the paper kept
4 + 86 on CAPE), and the reconstruction error of train and test windows projected onto
the basis (RMS axis-angle error per joint, radians), and writes the model and the
explained-variance plot.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from h4d.body.model import BodyModel  # noqa: E402
from h4d.data.windows import WINDOW, clip_starts  # noqa: E402
from h4d.model.lmm import LinearMotionModel  # noqa: E402
from h4d.model.lmm_plot import plot_explained_variance  # noqa: E402
from h4d.motion.clips import cmu_trials, load_clip, resolve_data_root  # noqa: E402


def split_windows(trials, data: Path, fps: float, stride: int) -> np.ndarray:
    windows = []
    for trial in tqdm(trials, desc="loading clips", unit="clip"):
        poses = load_clip(trial.trial, data, fps=fps).poses
        for start in clip_starts(poses.shape[0], stride):
            windows.append(poses[start : start + WINDOW])
    return np.stack(windows) if windows else np.zeros((0, WINDOW, 72), np.float32)


def rms_error(lmm: LinearMotionModel, windows: np.ndarray) -> float:
    """RMS over frames 1..29 and the 24 joints of the axis-angle residual norm (radians)."""
    poses = torch.as_tensor(windows, dtype=torch.float32)
    recon = lmm.decode(*lmm.project(poses))
    residual = (recon - poses)[:, 1:].reshape(len(windows), WINDOW - 1, 24, 3)
    return float(residual.square().sum(-1).mean().sqrt())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=None, help="data folder (default ../shared/data)")
    parser.add_argument("--out", type=Path, default=Path("runs/lmm"))
    parser.add_argument("--fps", type=float, default=30.0)
    parser.add_argument("--threshold", type=float, default=0.9)
    parser.add_argument("--max-trials", type=int, default=None, help="first N train trials only (quick runs)")
    args = parser.parse_args()
    body = BodyModel.load("open-smpl")
    args.data = resolve_data_root(args.data)  # relative to the CWD, then to the repository
    trials = cmu_trials(args.data)
    train = [t for t in trials if t.split == "train"][: args.max_trials]
    test = [t for t in trials if t.split == "test"][: args.max_trials]
    train_windows = split_windows(train, args.data, args.fps, stride=1)
    test_windows = split_windows(test, args.data, args.fps, stride=WINDOW)
    start = time.perf_counter()
    lmm = LinearMotionModel.fit(train_windows, args.fps, body.fingerprint, args.threshold, args.threshold)
    fit_s = time.perf_counter() - start
    args.out.mkdir(parents=True, exist_ok=True)
    lmm.save(args.out / "lmm.npz")
    plot_explained_variance(lmm, args.out / "lmm_explained_variance.png")
    report = {
        "train_trials": len(train),
        "train_windows": len(train_windows),
        "test_trials": len(test),
        "test_windows": len(test_windows),
        "threshold": args.threshold,
        "num_rot": lmm.num_rot,
        "num_body": lmm.num_body,
        "fit_s": round(fit_s, 2),
        "q_at_4_86": [
            float(np.cumsum(lmm.explained_variance_ratio_rot)[3]),
            float(np.cumsum(lmm.explained_variance_ratio_body)[85]),
        ],
        "rms_rad_train": rms_error(lmm, train_windows),
        "rms_rad_test": rms_error(lmm, test_windows) if len(test_windows) else None,
    }
    print(json.dumps(report))


if __name__ == "__main__":
    main()
