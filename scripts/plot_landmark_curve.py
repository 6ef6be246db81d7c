"""The landmark estimator's learning curve: validation 24-joint MPJPE and landmark error of
one or more `h4d landmarks train` runs against frames seen and training hours, as a PNG
(and the rows as JSON).

    python scripts/plot_landmark_curve.py runs/lm --labels "3e-3, weight loss" \
        -o docs/results/landmark_curve.png --json docs/results/landmark_curve.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from h4d.errors import InputError


def history(run: Path) -> list[dict]:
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
    args = parser.parse_args()
    labels = args.labels or [r.name for r in args.runs]
    if len(labels) != len(args.runs):
        parser.error("give one label per run")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from h4d.io import write_json_atomic

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    table = {}
    for run, label in zip(args.runs, labels):
        rows = history(run)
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
