"""Per-window segmentation scores of the captures task's recordings (RESULTS.md, "Depth
recordings with a room"): each stored window rendered as `h4d eval --tasks captures` renders it
(same setup, sensor and seed), segmented, and scored against the rendered person masks.

    python scripts/segmentation_windows.py out/open4d --split test_id,test --setup "1 camera, room" \
        --windows 12 -o docs/results/segmentation_windows/one_camera_12.json

`h4d eval` reports the mean over windows; this lists every window, so that one failing window
is seen (and what the segmentation removed: the planes' count, the frames with no person).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "src"))


def main(argv: list[str] | None = None) -> int:
    from tqdm import tqdm

    from h4d.body.model import BodyModel
    from h4d.data.captures import segmentation_scores
    from h4d.data.dataset import Open4DDataset
    from h4d.eval.tasks import CAPTURE_SETUPS, record_and_segment
    from h4d.io import write_json_atomic

    setups = {setup[0]: setup for setup in CAPTURE_SETUPS}
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("data", help="a built CMU-Open4D dataset folder (h4d data build)")
    parser.add_argument("--split", default="test,test_id", help="comma-separated splits (default test,test_id)")
    parser.add_argument("--setup", default="1 camera, room", choices=sorted(setups), help="a capture setup")
    parser.add_argument("--windows", type=int, default=12, help="the first N windows of each split (default 12)")
    parser.add_argument("--sensor", default="azure-nfov", help="the sensor (default azure-nfov, as the task)")
    parser.add_argument("-o", "--out", help="write the scores as JSON here")
    args = parser.parse_args(argv)
    if args.windows < 1:
        parser.error("--windows must be at least 1")
    body = BodyModel.load("open-smpl")
    faces = body.faces.numpy()
    report: dict = {"setup": args.setup, "sensor": args.sensor, "splits": {}}
    for split in args.split.split(","):
        dataset = Open4DDataset(args.data, split, n_points=1024, body=body)
        rows = []
        for index in tqdm(range(min(args.windows, len(dataset))), desc=split, unit="window"):
            item = dataset[index]
            world = item["vertices_clothed"].numpy() + item["trans"].numpy()[:, None]
            capture, _, pixels, segmentation, seconds = record_and_segment(
                world, faces, setups[args.setup], args.sensor, seed=index
            )
            scores = segmentation_scores(capture, pixels, segmentation.masks)
            rows.append(
                {
                    "window": index,
                    **scores,
                    "planes": segmentation.stats["planes"],
                    "empty_frames": segmentation.stats["empty_frames"],
                    "s_per_frame": seconds,
                }
            )
            print(
                f"{split} {index:3d}  precision {scores['precision']:.3f}  recall {scores['recall']:.3f}  "
                f"worst frame's recall {scores['frame_recall_min']:.3f}  "
                f"planes {segmentation.stats['planes']}  empty frames {segmentation.stats['empty_frames']}",
                flush=True,
            )
        report["splits"][split] = {
            "windows": rows,
            "min_precision": min(r["precision"] for r in rows),
            "min_recall": min(r["recall"] for r in rows),
            "min_frame_recall": min(r["frame_recall_min"] for r in rows),
        }
        print(
            f"{split}: lowest precision {report['splits'][split]['min_precision']:.3f}, "
            f"lowest recall {report['splits'][split]['min_recall']:.3f}, "
            f"lowest recall of one frame {report['splits'][split]['min_frame_recall']:.3f}"
        )
    if args.out:
        write_json_atomic(args.out, report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
