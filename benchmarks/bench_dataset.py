"""Open4DDataset throughput: training windows per second at N=8192 on one core.

    python benchmarks/bench_dataset.py [--data ../shared/data] [--windows 40] [--repeats 3]

Builds a small dataset in a temporary folder with the shipped open-smpl body, four real
CMU clips (retargeted by h4d.motion) and 1 cm normal-direction offsets with the clothing
pose-term basis (the offsets' values do not change the cost), then times __getitem__
on one thread (the loader samples with the fused Warp kernel when warp-lang is
installed: h4d.data.fast_sampling). Reports CPU time (time.process_time: what the window costs, robust to
other jobs on a shared machine) and wall time, best of `repeats`, and the parts:
pose term, posing (both meshes), surface sampling.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from h4d.body.model import BodyModel  # noqa: E402
from h4d.clothing.pose_term import build_pose_basis  # noqa: E402
from h4d.data.build import BuildConfig, BuildInputs, build_dataset  # noqa: E402
from h4d.data.compose import pose_window  # noqa: E402
from h4d.data.fast_sampling import sample_points, warp_available  # noqa: E402
from h4d.data.dataset import Open4DDataset  # noqa: E402
from h4d.data.pose_term import CLOTHING_POSE_TERM, ClothingPoseTerm, basis_extras  # noqa: E402
from h4d.data.sources import _pack  # noqa: E402
from h4d.data.store import Identities  # noqa: E402
from h4d.geometry.sampling import sample_surface  # noqa: E402


def vertex_normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    n = np.zeros_like(v)
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    for k in range(3):
        np.add.at(n, f[:, k], fn)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default="../shared/data")
    ap.add_argument("--windows", type=int, default=40)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    torch.set_num_threads(1)
    from h4d.motion import load_clip

    body = BodyModel.load("open-smpl")
    rest = body.rest_joints().numpy()[0]
    clips = [load_clip(t, args.data, rest_joints=rest) for t in ("60_01", "02_02", "02_04", "49_04")]
    packed = _pack(
        ["60_01", "02_02", "02_04", "49_04"],
        ["60", "02", "02", "49"],
        ["train", "test", "test", "novel"],
        ["cmu"] * 4,
        [c.poses for c in clips],
        [c.trans for c in clips],
        30.0,
    )
    rng = np.random.default_rng(0)
    betas = rng.normal(0, 1, (2, 10)).astype(np.float32)
    with torch.no_grad():
        v_shaped = body.shaped(torch.from_numpy(betas)).numpy()
        joints = body.rest_joints(torch.from_numpy(betas)).numpy()
    faces = body.faces.numpy()
    offsets = np.stack([0.01 * vertex_normals(v, faces) for v in v_shaped]).astype(np.float32)
    bases = [
        build_pose_basis(offsets[k], v_shaped[k], joints[k], body.segmentation.numpy(), body.weights.numpy())
        for k in range(2)
    ]
    ids = Identities(
        np.array(["a", "b"]), np.array(["train", "test"]), np.array(["{}", "{}"]), betas, offsets, basis_extras(bases)
    )
    inputs = BuildInputs(
        packed, ids, body, "open-smpl", ClothingPoseTerm(ids, body), CLOTHING_POSE_TERM, {"kind": "bench"}
    )
    with tempfile.TemporaryDirectory() as tmp:
        build_dataset(
            inputs, Path(tmp), BuildConfig(n_points=8192, n_val=2, eval_counts={"test": 2, "test_id": 2, "novel": None})
        )
        ds = Open4DDataset(tmp, "train", n_points=8192, seed=0)
        n = min(args.windows, len(ds))
        ds[0]  # warm-up
        cpu, wall = [], []
        for _ in range(args.repeats):
            c0, t0 = time.process_time(), time.perf_counter()
            for i in range(n):
                ds[i]
            cpu.append((time.process_time() - c0) / n)
            wall.append((time.perf_counter() - t0) / n)
        item = ds[1]
        poses, offsets = item["poses"], ds.identities.offsets[item["identity"]]
        offsets_t = torch.from_numpy(offsets)
        g = torch.Generator().manual_seed(0)
        parts = {
            "pose term": lambda: ds.pose_offsets_fn(item["identity"], offsets_t, poses),
            "posing": lambda: pose_window(body, lambda i, o, p: item["offsets"], 0, item["betas"], offsets_t, poses),
            "sampling (torch reference)": lambda: sample_surface(item["vertices_clothed"], body.faces, 8192, g),
        }
        if warp_available():
            parts["sampling (loader: warp)"] = lambda: sample_points(item["vertices_clothed"], body.faces, 8192, g)
        cost = {}
        with torch.no_grad():
            for name, fn in parts.items():
                fn()
                runs = []
                for _ in range(5):
                    c0 = time.process_time()
                    fn()
                    runs.append(time.process_time() - c0)
                cost[name] = min(runs) * 1000
    per = min(cpu)
    print(f"sampler: {'warp' if warp_available() else 'torch'}")
    print(
        f"Open4DDataset train, N=8192, T=30, V={body.num_vertices}, 1 thread: {1 / per:.1f} windows/s of CPU "
        f"({per * 1000:.1f} ms CPU/window; wall {min(wall) * 1000:.1f} ms, {1 / min(wall):.1f} windows/s)"
    )
    print("  parts (ms CPU): " + ", ".join(f"{k} {v:.1f}" for k, v in cost.items()))


if __name__ == "__main__":
    main()
