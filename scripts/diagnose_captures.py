"""Where one camera's error comes from: the captures task's one-camera recordings of the first
windows, reconstructed feed-forward from inputs that remove one difference from the clean
points at a time (RESULTS.md, "Depth recordings with a room").

    python scripts/diagnose_captures.py out/open4d --split test --windows 12 -o docs/results/captures_diagnosis/test.json

Rows (PVE / MPJPE / PA-MPJPE, mm, against the true bodies in the world):
- `segmented`: the recording with the room, segmented (the captures task's one-camera row);
- `true mask`: the same recording, the person's points taken from the rendered mask instead;
- `ideal view`: the person alone seen by the same camera, no noise, flying or dropped pixels;
- `ideal view, true translation`: the same with the true translation given (none estimated);
- `clean points` and `clean points, true translation`: the stored whole clouds.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "src"))


def main(argv: list[str] | None = None) -> int:
    from tqdm import tqdm

    from h4d.apps.reconstruct import reconstruct
    from h4d.data.captures import CaptureConfig, capture_points, render_recording
    from h4d.data.dataset import Open4DDataset
    from h4d.eval.scoring import body_scores
    from h4d.eval.tasks import CAPTURE_SETUPS, record_and_segment
    from h4d.io import write_json_atomic
    from h4d.model.checkpoint import load_trained_model
    from h4d.paths import shipped_checkpoint

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("data", help="a built CMU-Open4D dataset folder (h4d data build)")
    parser.add_argument("--split", default="test", help="the split (default test)")
    parser.add_argument("--windows", type=int, default=12, help="the first N windows (default 12)")
    parser.add_argument("-o", "--out", help="write the scores as JSON here")
    args = parser.parse_args(argv)
    if args.windows < 1:
        parser.error("--windows must be at least 1")
    model, stage, _ = load_trained_model(shipped_checkpoint(), "cpu")  # what `h4d eval` measures
    faces = model.body.faces.numpy()
    dataset = Open4DDataset(args.data, args.split, n_points=None, body=model.body)  # as `h4d eval` reads it
    rows: dict[str, list[dict]] = {}
    for index in tqdm(range(min(args.windows, len(dataset))), desc=args.split, unit="window"):
        item = dataset[index]
        trans = item["trans"].numpy()[:, None]
        world = item["vertices_clothed"].numpy() + trans
        truth = (item["vertices_naked"].numpy() + trans, item["keypoints"].numpy() + trans)
        common = dict(stage=stage, n_points=1024, seed=index, progress=False)

        def score(name: str, frames: list, **kwargs) -> None:
            result = reconstruct(model, frames, **common, **kwargs)
            rows.setdefault(name, []).append(body_scores(result.vertices_naked, result.keypoints, *truth))

        one_camera = next(setup for setup in CAPTURE_SETUPS if setup[0] == "1 camera, room")
        capture, points, pixels, segmentation, _ = record_and_segment(world, faces, one_camera, seed=index)
        masks = segmentation.masks
        viewpoints = capture.viewpoints()
        score("segmented", [p[m] for p, m in zip(points, masks)], viewpoints=viewpoints)
        truth_masks = [capture.mask[:, t].reshape(-1)[pixels[t]] for t in range(len(points))]
        score("true mask", [p[m] for p, m in zip(points, truth_masks)], viewpoints=viewpoints)
        ideal = CaptureConfig(views=1, room=False, noise=False, flying_pixels=0.0, dropout=0.0)
        alone, _ = capture_points(render_recording(world, faces, ideal, seed=index))
        score("ideal view", alone, viewpoints=viewpoints)
        score("ideal view, true translation", alone, partial=True, known_translation=trans[:, 0])
        clean = [p + t for p, t in zip(item["points"].numpy(), trans)]
        score("clean points", clean)
        score("clean points, true translation", clean, known_translation=trans[:, 0])
    report = {
        "split": args.split,
        "windows": len(next(iter(rows.values()))),
        "rows": {name: {k: float(np.mean([r[k] for r in rs])) for k in rs[0]} for name, rs in rows.items()},
    }
    for name, row in report["rows"].items():
        print(f"{name:32s} PVE {row['pve_mm']:6.1f}  MPJPE {row['mpjpe_mm']:6.1f}  PA-MPJPE {row['pa_mpjpe_mm']:6.1f}")
    if args.out:
        write_json_atomic(args.out, report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
