"""Refining the feed-forward answer, as `h4d reconstruct --refine` runs it (world points, the
translation estimated): feed-forward against fast-fit variants on the same windows.

    python scripts/compare_refine.py --data out/open4d --windows 4-15 \
        --variant "fast, no landmarks:landmark_weight=0" --variant "fast:" -o refine.json

A variant is NAME:KEY=VALUE;KEY=VALUE..., FitConfig.fast() with those fields changed ("NAME:"
is the fast fit itself). Scores: h4d.eval.scoring.body_scores per window, their means, and the
seconds per window on one torch thread.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import fields

import torch

from h4d.apps.reconstruct import reconstruct
from h4d.data.dataset import Open4DDataset
from h4d.eval.scoring import body_scores, mean_scores
from h4d.fit.autodecode import FitConfig
from h4d.io import write_json_atomic
from h4d.model.checkpoint import load_trained_model
from h4d.paths import shipped_checkpoint


def parse_variant(text: str) -> tuple[str, FitConfig]:
    name, _, assignments = text.partition(":")
    defaults = FitConfig.fast()
    known = {f.name for f in fields(FitConfig)}
    changes: dict = {}
    for assignment in filter(None, (a.strip() for a in assignments.split(";"))):
        key, _, value = assignment.partition("=")
        if key not in known:
            raise SystemExit(f"unknown FitConfig field '{key}'")
        kind = type(getattr(defaults, key))
        if kind is bool:
            changes[key] = value.lower() in ("1", "true", "yes")
        else:  # a field whose default is None holds a number
            changes[key] = (int if kind is type(None) else kind)(value)
    return name.strip(), FitConfig.fast(**changes)


def parse_windows(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        first, _, last = part.partition("-")
        out += list(range(int(first), int(last or first) + 1))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", required=True)
    parser.add_argument("--split", default="test")
    parser.add_argument("--windows", default="0-11", help="e.g. 0-11 or 0,3,5-9")
    parser.add_argument("--checkpoint", default=str(shipped_checkpoint()))
    parser.add_argument("--variant", action="append", default=[], help="NAME:KEY=VALUE;... (repeatable)")
    parser.add_argument("-o", "--out", required=True)
    args = parser.parse_args()
    torch.set_num_threads(1)
    model, stage, payload = load_trained_model(args.checkpoint)
    model.eval()
    n_points = int(payload["config"]["data"]["n_points"])
    dataset = Open4DDataset(args.data, args.split, n_points=n_points, body=model.body)
    variants = {"feed-forward": None} | dict(parse_variant(v) for v in args.variant)
    rows: dict[str, list] = {name: [] for name in variants}
    seconds = dict.fromkeys(variants, 0.0)
    windows = parse_windows(args.windows)
    for index in windows:
        item = dataset[index]
        trans = item["trans"].numpy()[:, None]
        frames = [p + t for p, t in zip(item["points"].numpy(), trans)]
        truth = (item["vertices_naked"].numpy() + trans, item["keypoints"].numpy() + trans)
        for name, config in variants.items():
            start = time.perf_counter()
            rec = reconstruct(model, frames, stage=stage, refine=config, n_points=n_points, seed=index, progress=False)
            seconds[name] += time.perf_counter() - start
            rows[name].append({"window": index, **body_scores(rec.vertices_naked, rec.keypoints, *truth)})
        print(index, {name: round(r[-1]["mpjpe_mm"], 1) for name, r in rows.items()}, flush=True)
    summary = {
        name: {
            **{k: v for k, v in mean_scores([{k: v for k, v in r.items() if k != "window"} for r in rs]).items()},
            "seconds_per_window": seconds[name] / len(windows),
            "config": None if variants[name] is None else variants[name].__dict__,
        }
        for name, rs in rows.items()
    }
    for name, s in summary.items():
        print(
            f"{name:24s} PVE {s['pve_mm']:.1f}  MPJPE {s['mpjpe_mm']:.1f}  PA-MPJPE {s['pa_mpjpe_mm']:.1f}  "
            f"accel {s['accel_error_mm']:.1f}  {s['seconds_per_window']:.1f} s/window"
        )
    write_json_atomic(
        args.out,
        {"checkpoint": args.checkpoint, "split": args.split, "windows": windows, "mean": summary, "per_window": rows},
    )


if __name__ == "__main__":
    main()
