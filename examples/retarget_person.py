"""Motion retargeting: the person of one sequence (shape and clothing) doing the motion of
another, with the shipped model.

    python examples/retarget_person.py PERSON/ MOTION/ -o retargeted
    python examples/retarget_person.py --demo -o retarget-demo   # two synthetic people
"""

import argparse
from pathlib import Path

import numpy as np
import torch
import trimesh

import h4d
from h4d.viz.gltf import write_glb_sequence

parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
parser.add_argument("person", nargs="?", type=Path, help="frames of the person (folder)")
parser.add_argument("motion", nargs="?", type=Path, help="frames of the motion (folder)")
parser.add_argument("-o", "--out", type=Path, default=Path("h4d-retarget"))
parser.add_argument("--demo", action="store_true", help="a tall person standing still and a short one stepping")
args = parser.parse_args()
args.out.mkdir(parents=True, exist_ok=True)

if args.demo:
    body = h4d.BodyModel.load("open-smpl")
    tall, short = torch.zeros(30, 10), torch.zeros(30, 10)
    tall[:, 0], short[:, 0] = 2.0, -2.0  # the first shape component: overall size
    still, stepping = torch.zeros(30, 72), torch.zeros(30, 72)
    stepping[:, 3] = 0.6 * torch.sin(torch.arange(30) / 4.0)
    stepping[:, 6] = -stepping[:, 3]
    with torch.no_grad():
        person = body(tall, still, torch.tensor([[0.0, 1.0, 0.0]]).expand(30, 3)).vertices.numpy()
        motion = body(short, stepping, torch.tensor([[0.0, 0.9, 0.0]]).expand(30, 3)).vertices.numpy()

    def scan(vertices, t):  # area-uniform surface points, as a scanner gives
        return np.asarray(trimesh.Trimesh(vertices, body.faces.numpy(), process=False).sample(4000, seed=t))

    args.person = [scan(v, t) for t, v in enumerate(person)]  # the API takes arrays as well as folders
    args.motion = [scan(v, t) for t, v in enumerate(motion)]
elif args.person is None or args.motion is None:
    parser.error("give the person's and the motion's folders, or --demo")

result = h4d.retarget(args.person, args.motion, h4d.load_model())
result.save(args.out / "result.npz")
glb = write_glb_sequence(args.out / "retargeted.glb", result.vertices_clothed, result.faces)
height = result.vertices_naked[0, :, 1].max() - result.vertices_naked[0, :, 1].min()
print(f"{result.num_frames} frames -> {glb}; the retargeted body is {height:.2f} m tall")
