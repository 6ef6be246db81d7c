"""The landmark estimator's learning curve: validation 24-joint MPJPE and landmark error of
one or more `h4d landmarks train` runs against frames seen and training hours, as a PNG
(and the rows as JSON).

    python scripts/plot_landmark_curve.py runs/lm --labels "3e-3, weight loss" \
        -o docs/results/landmark_curve.png --json docs/results/landmark_curve.json
    python scripts/plot_landmark_curve.py runs/lm runs/lm4 --chain --labels "one run, restarts" ...

A run folder holds `history.json`; a resume checkpoint (`last.pt`) may stand in for it. With
`--chain` the runs are one training history, each started from the one before (`--init`): their
steps, frames and hours are added after the previous run's last row, drawn as one curve.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from h4d.errors import InputError


def history(run: Path) -> list[dict]:
    if run.suffix == ".pt":  # a landmark training checkpoint with its history (last.pt)
        import torch

        payload = torch.load(run, map_location="cpu", weights_only=True)
        if not isinstance(payload, dict) or not payload.get("history"):
            raise InputError("holds no training history (a last.pt of `h4d landmarks train` does)", run)
        return list(payload["history"])
    path = run / "history.json"
    if not path.is_file():
        raise InputError("no history.json (is this an `h4d landmarks train` run folder?)", run)
    rows = json.loads(path.read_text())
    if not isinstance(rows, list) or not rows or not all("mpjpe24_mm" in r for r in rows):
        raise InputError("history.json holds no validation rows", path)
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--labels", nargs="*", default=None)
    parser.add_argument("-o", "--output", type=Path, required=True)
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--chain", action="store_true", help="the runs continue one another: one curve")
    args = parser.parse_args()
    labels = args.labels or [r.name for r in args.runs]
    if len(labels) != (1 if args.chain else len(args.runs)):
        parser.error("give one label per run (one in all with --chain)")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from h4d.io import write_json_atomic

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    table = {}
    runs = [history(r) for r in args.runs]
    if args.chain:
        chained: list[dict] = []
        for rows in runs:
            last = chained[-1] if chained else {"step": 0, "frames": 0, "seconds": 0.0}
            chained += [
                {
                    **r,
                    "step": r["step"] + last["step"],
                    "frames": r["frames"] + last["frames"],
                    "seconds": r["seconds"] + last["seconds"],
                }
                for r in rows
            ]
        runs = [chained]
    for rows, label in zip(runs, labels):
        frames = [r["frames"] / 1000 for r in rows]
        hours = [r["seconds"] / 3600 for r in rows]
        for ax, x in zip(axes, (frames, hours)):
            ax.plot(x, [r["mpjpe24_mm"] for r in rows], "o-", label=f"{label}: joints")
            ax.plot(x, [r["landmark_mm"] for r in rows], "s--", alpha=0.6, label=f"{label}: all 93 landmarks")
        table[label] = rows
    axes[0].set_xlabel("training frames seen (thousands)")
    axes[1].set_xlabel("training hours (wall clock, 2 threads, validation included)")
    for ax in axes:
        ax.set_ylabel("validation error (mm)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("per-frame landmark estimator: 24-joint pelvis-relative MPJPE on 25 val windows")
    fig.tight_layout()
    args.output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.output, dpi=110)
    if args.json:
        write_json_atomic(args.json, table)
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
