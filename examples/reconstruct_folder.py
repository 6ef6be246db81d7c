"""Reconstruct a folder of per-frame scans (point clouds or meshes) with the shipped model and
save the clothed bodies as an animated .glb and the arrays as .npz.

    python examples/reconstruct_folder.py SCANS/ -o scans-h4d [--refine fast]
    python examples/reconstruct_folder.py --demo -o demo-h4d   # makes a folder of scans first
"""

import argparse
from pathlib import Path

import numpy as np
import torch
import trimesh

import h4d
from h4d.viz.gltf import write_glb_sequence

parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
parser.add_argument("folder", nargs="?", type=Path, help="folder of .ply / .obj / .npy / .npz frames")
parser.add_argument("-o", "--out", type=Path, default=Path("h4d-reconstruction"))
parser.add_argument("--refine", choices=("none", "fast", "reference"), default="none")
parser.add_argument("--demo", action="store_true", help="write 30 frames of a body stepping in place as the input")
args = parser.parse_args()
args.out.mkdir(parents=True, exist_ok=True)

if args.demo:  # 30 clouds of 4000 points on a body swinging its legs, 1 m in front of the origin
    body = h4d.BodyModel.load("open-smpl")
    poses = torch.zeros(30, 72)
    poses[:, 3] = 0.5 * torch.sin(torch.arange(30) / 4.0)  # left hip
    poses[:, 6] = -poses[:, 3]  # right hip
    with torch.no_grad():
        vertices = body(torch.zeros(30, 10), poses, torch.tensor([[0.0, 0.95, 1.0]]).expand(30, 3)).vertices.numpy()
    args.folder = args.out / "demo-scans"
    args.folder.mkdir(exist_ok=True)
    for t, v in enumerate(vertices):
        scan = trimesh.Trimesh(v, body.faces.numpy(), process=False).sample(4000, seed=t)  # area-uniform, as a scanner
        np.save(args.folder / f"scan_{t:03d}.npy", np.asarray(scan))
elif args.folder is None:
    parser.error("give a folder of scans, or --demo")

model = h4d.load_model()
result = h4d.reconstruct(args.folder, model, refine=args.refine)
result.save(args.out / "result.npz")
glb = write_glb_sequence(args.out / "clothed.glb", result.vertices_clothed, result.faces)
print(f"{result.num_frames} frames in {len(result.windows)} window(s) -> {args.out / 'result.npz'}, {glb}")
print(f"pelvis path: {np.round(result.keypoints[0, 0], 2)} -> {np.round(result.keypoints[-1, 0], 2)} m")
