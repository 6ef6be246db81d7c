"""Import a BVH (or ASF/AMC, AMASS .npz, CMU trial id) onto the open body and export an
animated .glb that opens in Blender, three.js or any glTF viewer.

    python examples/bvh_to_glb.py MOTION.bvh -o walk.glb [--seconds 4]
"""

import argparse

import torch

import h4d
from h4d.viz.gltf import write_glb_sequence

parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
parser.add_argument("motion", help="BVH / ASF-AMC / AMASS file, CAPE folder or CMU trial id (e.g. 05_01)")
parser.add_argument("-o", "--output", default="motion.glb")
parser.add_argument("--seconds", type=float, default=4.0, help="length to export (default 4 s)")
args = parser.parse_args()

clip = h4d.load_motion(args.motion, fps=30.0)  # SMPL poses (T, 72) and translations (T, 3), 30 fps
frames = min(clip.num_frames, max(1, int(args.seconds * clip.fps)))
body = h4d.BodyModel.load("open-smpl")
with torch.no_grad():
    posed = body(torch.zeros(frames, 10), torch.as_tensor(clip.poses[:frames]), torch.as_tensor(clip.trans[:frames]))
path = write_glb_sequence(args.output, posed.vertices.numpy(), body.faces.numpy(), fps=clip.fps)
print(f"{clip.source}: {frames} of {clip.num_frames} frames -> {path}")
