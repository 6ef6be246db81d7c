"""Training throughput (windows/s) per stage and peak memory, for the `cpu` and `tiny` configs.

    python benchmarks/bench_train.py --data out/open4d [--configs cpu tiny] [--steps 40]

`cpu` trains on a built open-smpl dataset (--data); `tiny` on the toy dataset of the tests
(built in a temporary folder), since its body is a test stand-in. Each (config, stage) runs
`h4d.train.trainer.train` in a fresh process, so the peak RSS (resource.ru_maxrss) is that
run's own. Windows/s counts windows through one optimizer step (a loaded batch is used for
`steps_per_batch` steps) and includes data loading; the first logged interval (warm-up)
and validation are excluded. Stage 2 starts from the stage-1 checkpoint of the same run.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import platform
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO / "src"), str(REPO / "tests")]


def _run(queue, config_name: str, stage: int, data: str, out: str, steps: int, init: str | None, toy: bool) -> None:
    import torch

    from h4d.train.config import load_run_config
    from h4d.train.trainer import TrainRequest, train

    config = load_run_config(config_name)
    spb = config.train.stage(stage).steps_per_batch
    log_every = max(spb, (steps // 4) // spb * spb)  # whole batches per interval
    config = load_run_config(
        config_name,
        [
            f"train.log_every={log_every}",
            "train.val_every=1000000",
            "train.checkpoint_every=1000000",
            "train.val_windows=1",
        ],
    )
    body = pose_offsets_fn = None
    if toy:
        from conftest import make_toy_body_arrays, toy_pose_offsets
        from h4d.body.model import BodyModel

        body, pose_offsets_fn = BodyModel(make_toy_body_arrays(), name="toy"), toy_pose_offsets
    start = time.perf_counter()
    result = train(
        TrainRequest(
            config,
            stage,
            Path(data),
            Path(out),
            init=Path(init) if init else None,
            max_steps=steps,
            body=body,
            pose_offsets_fn=pose_offsets_fn,
            progress=False,
        )
    )
    rows = result.history["train"][1:] or result.history["train"]
    rates = [row["windows_per_s"] for row in rows]
    queue.put(
        {
            "config": config_name,
            "stage": stage,
            "steps": result.step,
            "batch": config.train.stage(stage).batch_size,
            "points": config.data.n_points,
            "windows_per_s": statistics.median(rates),
            "s_per_step": config.train.stage(stage).batch_size / statistics.median(rates),
            "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
            "threads": torch.get_num_threads(),
            "wall_s": time.perf_counter() - start,
        }
    )


def run_in_child(*args) -> dict:
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    proc = ctx.Process(target=_run, args=(queue, *args))
    proc.start()
    result = queue.get()
    proc.join()
    return result


def toy_dataset(root: Path) -> Path:
    from conftest import make_toy_body_arrays, make_toy_inputs
    from h4d.body.model import BodyModel
    from h4d.data.build import BuildConfig, build_dataset

    body = BodyModel(make_toy_body_arrays(), name="toy")
    build_dataset(
        make_toy_inputs(body),
        root,
        BuildConfig(n_points=256, n_val=5, eval_counts={"test": 6, "test_id": 4, "novel": None}),
    )
    return root


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default="out/open4d", help="built open-smpl dataset for the cpu config")
    ap.add_argument("--configs", nargs="+", default=["cpu", "tiny"])
    ap.add_argument("--steps", type=int, default=40, help="optimizer steps per stage")
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.configs:
            toy = name == "tiny"
            data = str(toy_dataset(Path(tmp) / "toy")) if toy else args.data
            if not toy and not (Path(data) / "manifest.json").is_file():
                sys.exit(f"{data}: not a built dataset (run `h4d data build --out {data}`)")
            run_dir = Path(tmp) / f"run-{name}"
            s1 = run_in_child(name, 1, data, str(run_dir / "s1"), args.steps, None, toy)
            s2 = run_in_child(name, 2, data, str(run_dir / "s2"), args.steps, str(run_dir / "s1" / "last.pt"), toy)
            rows += [s1, s2]
            for row in (s1, s2):
                print(json.dumps(row))
    print(
        f"\nmachine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
        f"load average {os.getloadavg()[0]:.1f}"
    )
    print("| config | stage | batch | points | windows/s | s/step | peak RSS (MiB) | threads |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        print(
            f"| {r['config']} | {r['stage']} | {r['batch']} | {r['points']} | {r['windows_per_s']:.2f} | "
            f"{r['s_per_step']:.2f} | {r['peak_rss_mib']:.0f} | {r['threads']} |"
        )


if __name__ == "__main__":
    main()
