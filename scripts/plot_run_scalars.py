"""One TensorBoard scalar of several training runs against the step, as a PNG (e.g. the
per-point head's part accuracy across stage-0 runs).

    python scripts/plot_run_scalars.py runs/a runs/b --labels "yaw augmented" "no augmentation" \
        --tag train/point_part_accuracy -o docs/results/part_head_stage0.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

from h4d.errors import InputError


def scalars(run: Path, tag: str) -> tuple[list[int], list[float]]:
    """(steps, values) of `tag` in run/tb, the last value logged at each step (a resumed run
    logs some steps twice)."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = EventAccumulator(str(run / "tb"), size_guidance={"scalars": 0})
    events.Reload()
    if tag not in events.Tags().get("scalars", []):
        raise InputError(f"no scalar '{tag}' in the TensorBoard log", run / "tb")
    by_step = {e.step: e.value for e in events.Scalars(tag)}
    steps = sorted(by_step)
    return steps, [by_step[s] for s in steps]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", type=Path, nargs="+", help="run folders (each with tb/)")
    parser.add_argument("--labels", nargs="+", default=None)
    parser.add_argument("--tag", default="train/point_part_accuracy")
    parser.add_argument("--title", default=None)
    parser.add_argument("-o", "--output", type=Path, required=True)
    args = parser.parse_args()
    labels = args.labels or [run.name for run in args.runs]
    if len(labels) != len(args.runs):
        parser.error(f"{len(labels)} labels for {len(args.runs)} runs")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from h4d.io import atomic_path

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for run, label in zip(args.runs, labels):
        steps, values = scalars(run, args.tag)
        ax.plot(steps, values, label=label)
    ax.set_xlabel("step")
    ax.set_ylabel(args.tag)
    ax.set_title(args.title or args.tag)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    with atomic_path(args.output) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    plt.close(fig)
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
