"""The shipped model's learning curve across runs and resumes: validation PVE, MPJPE,
PA-MPJPE (where recorded) and frame-0 heading error against windows seen and training hours.

    python scripts/learning_curve.py RUN_DIR[:WINDOWS_BEFORE:HOURS_BEFORE] ... \
        -o docs/results/learning_curve.png --json docs/results/learning_curve.json \
        [--previous docs/results/learning_curve.json]

Each RUN_DIR is an `h4d train` run folder (history.json, config.yaml). A run that continues
another (a warm start, stage 2 from stage 1) is given the windows and hours seen before it,
so the curves join up. Windows = optimizer steps x batch size (one step per loaded batch);
hours = the logged training rate integrated over the steps (validation time excluded), on
one core of the development machine.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from h4d.config import read_yaml  # noqa: E402
from h4d.io import write_json_atomic  # noqa: E402


def run_points(run: Path, windows_before: float, hours_before: float) -> list[dict]:
    history = json.loads((run / "history.json").read_text())
    config = read_yaml(run / "config.yaml")
    stage = 2 if any("offsets_mm" in v for v in history["val"]) else 1
    batch = int(config["train"][f"stage{stage}"]["batch_size"])
    seconds, previous, clock = [], 0, 0.0
    for row in history["train"]:  # each row covers the steps since the previous row
        clock += (row["step"] - previous) * batch / max(row["windows_per_s"], 1e-9)
        seconds.append((row["step"], clock))
        previous = row["step"]
    points = []
    for val in history["val"]:
        at = max([c for s, c in seconds if s <= val["step"]], default=0.0)
        points.append(
            {
                "run": run.name if run.name not in ("stage1", "stage2") else f"{run.parent.name}/{run.name}",
                "stage": stage,
                "step": val["step"],
                "windows": windows_before + val["step"] * batch,
                "hours": hours_before + at / 3600.0,
                **{k: val[k] for k in ("pve_mm", "mpjpe_mm", "pa_mpjpe_mm", "heading_deg") if k in val},
            }
        )
    return points


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+")
    parser.add_argument("-o", "--output", type=Path, required=True)
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument(
        "--previous",
        type=Path,
        default=None,
        help="points of earlier runs (a --json this script wrote) whose run folders are gone",
    )
    args = parser.parse_args()
    fresh = []
    for spec in args.runs:
        path, *offsets = spec.split(":")
        windows_before, hours_before = (float(offsets[0]), float(offsets[1])) if offsets else (0.0, 0.0)
        fresh += run_points(Path(path), windows_before, hours_before)
    # a run given again replaces its stored points (re-running the command does not duplicate them)
    again = {p["run"] for p in fresh}
    points = [p for p in (json.loads(args.previous.read_text()) if args.previous else []) if p["run"] not in again]
    points += fresh
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    for i, run in enumerate(dict.fromkeys(p["run"] for p in points)):
        mine = [p for p in points if p["run"] == run]
        hours, colour = [p["hours"] for p in mine], plt.get_cmap("tab20")(i % 20)  # one colour per run
        axes[0].plot(hours, [p["mpjpe_mm"] for p in mine], marker=".", color=colour, label=run)
        axes[0].plot(hours, [p["pve_mm"] for p in mine], ls="--", color=colour)
        if any("pa_mpjpe_mm" in p for p in mine):
            axes[0].plot(
                [p["hours"] for p in mine if "pa_mpjpe_mm" in p],
                [p["pa_mpjpe_mm"] for p in mine if "pa_mpjpe_mm" in p],
                ls=":",
                color=colour,
            )
        axes[1].plot(hours, [p["heading_deg"] for p in mine], marker=".", color=colour, label=run)
    axes[0].set(
        xlabel="training hours (one core)",
        ylabel="validation error (mm)",
        title="body error: MPJPE (solid), PVE (dashed), PA-MPJPE (dotted)",
    )
    axes[1].set(xlabel="training hours (one core)", ylabel="degrees", title="frame-0 heading error (mean)")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), title="run", title_fontsize=7)
    fig.tight_layout()
    args.output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.output, dpi=110)
    if args.json is not None:
        write_json_atomic(args.json, points)
    print(f"wrote {args.output}" + (f" and {args.json}" if args.json else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
