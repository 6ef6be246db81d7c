"""`h4d eval --tasks ...`: every task of PROTOCOL.md on the stored evaluation windows, for
one checkpoint, on each asked split; JSON, markdown tables laid out like the paper's
(Table 1 I-III, the noise curve of Fig. 6 as a PNG, run times as Table 4).

    results = run_benchmark(checkpoint, data, tasks=TASKS, splits=("test",), options=...)
    write_report(results, out_folder)
"""

from __future__ import annotations

import platform
import sys
import time
from pathlib import Path

import numpy as np
import torch

from h4d.data.dataset import Open4DDataset
from h4d.data.windows import NOISE_SIGMAS_MM
from h4d.errors import InputError
from h4d.eval import tasks as T
from h4d.eval.recovery import evaluate_mean_pose, evaluate_model, evenly_spaced_frames, mean_training_pose

TASKS = (
    "recovery",
    "reconstruction",
    "retargeting",
    "completion",
    "prediction",
    "spatial",
    "noise",
    "sequences",
    "novel",
    "runtime",
)
# beyond PROTOCOL.md (asked by name, not part of 'all'): recordings with a room and depth cameras
EXTRA_TASKS = ("captures",)
# which tasks PROTOCOL.md runs on which evaluation set: the novel-motion set is scored by
# feed-forward recovery and by auto-decoding ("novel"); the run times are measured once
SPLIT_TASKS = {
    "test": tuple(t for t in TASKS if t != "novel") + EXTRA_TASKS,
    "test_id": tuple(t for t in TASKS if t not in ("novel", "runtime", "sequences")) + EXTRA_TASKS,
    "novel": ("recovery", "novel"),
}


def run_benchmark(
    model,
    stage: int,
    data: str | Path,
    tasks: tuple[str, ...] = TASKS,
    splits: tuple[str, ...] = ("test",),
    options: T.TaskOptions | None = None,
    noise_levels: tuple[float, ...] = NOISE_SIGMAS_MM,
    checkpoint: str = "",
) -> dict:
    options = options or T.TaskOptions()
    unknown = sorted(set(tasks) - set(TASKS) - set(EXTRA_TASKS))
    if unknown:
        raise InputError(f"unknown tasks {unknown}; choose from {', '.join(TASKS + EXTRA_TASKS)} or 'all'")
    plan, notes = split_plan(tasks, splits)
    for note in notes:
        print(f"h4d eval: {note}", file=sys.stderr)
    results: dict = {
        "checkpoint": checkpoint,
        "stage": stage,
        "machine": machine(),
        "options": _options(options),
        "splits": {},
    }
    for split, own in plan.items():
        dataset = Open4DDataset(data, split, n_points=None, body=model.body)
        out: dict = {}
        for task in own:
            start = time.perf_counter()
            out[task] = _run_task(task, model, stage, dataset, options, noise_levels, data)
            out[task]["seconds"] = round(time.perf_counter() - start, 1)
        results["splits"][split] = out
    return results


def split_plan(tasks: tuple[str, ...], splits: tuple[str, ...]) -> tuple[dict[str, tuple[str, ...]], list[str]]:
    """The asked tasks that PROTOCOL.md runs on each split, in the asked order (the run times
    once: on test, or on the first split when test is not asked), and a note for each split
    that gets none (it is left out rather than written as an empty table). No task on any
    split is an error."""
    plan, notes = {}, []
    for i, split in enumerate(splits):
        own = SPLIT_TASKS.get(split, TASKS)
        if "test" not in splits and i == 0:
            own = own + ("runtime",)
        picked = tuple(t for t in tasks if t in own)
        if picked:
            plan[split] = picked
        else:
            notes.append(
                f"split {split!r} left out: PROTOCOL.md runs none of {', '.join(tasks)} on it "
                f"(it runs {', '.join(own)})"
            )
    if not plan:
        raise InputError("; ".join(notes) + ": nothing to run")
    return plan, notes


def _run_task(task, model, stage, dataset, options, noise_levels, data) -> dict:
    if task == "recovery":
        subset = options.recovery_cap()
        frames = evenly_spaced_frames(30, 4)
        ff = Open4DDataset(dataset.root, dataset.split, n_points=options.n_points, body=model.body)
        rows = {
            f"H4D stage {stage}": evaluate_model(
                model, stage, ff, subset, offset_frames=frames, progress=options.progress
            )
        }
        if stage == 2:
            rows["LMM only (stage-1 decode)"] = evaluate_model(model, 1, ff, subset, progress=options.progress)
        rows["mean pose"] = evaluate_mean_pose(model.body, ff, mean_training_pose(data), subset)
        return rows
    if task == "reconstruction":
        return T.reconstruction(model, stage, dataset, options)
    if task == "retargeting":
        return T.retargeting(model, stage, dataset, options)
    if task == "completion":
        return T.temporal_completion(model, stage, dataset, options)
    if task == "prediction":
        return T.future_prediction(model, stage, dataset, options)
    if task == "spatial":
        return T.spatial_completion(model, stage, dataset, options)
    if task == "captures":
        return T.captures(model, stage, dataset, options)
    if task == "noise":
        return {
            f"{sigma:g}": T.temporal_completion(
                model, stage, dataset, options, noise_mm=float(sigma), task="noise_robustness"
            )
            for sigma in noise_levels
        }
    if task == "sequences":
        return T.long_sequences(model, stage, dataset, options)
    if task == "novel":
        return T.novel_fitting(model, stage, dataset, options)
    if task == "runtime":
        return runtime(model, stage, dataset, options)
    raise AssertionError(task)


def runtime(model, stage: int, dataset, options: T.TaskOptions) -> dict:
    """Forward seconds per window (encode + decode of all 30 clothed frames) and fitting
    seconds per window (options.fit), medians over `options.runtime_windows` windows
    (fitting over options.runtime_fit_windows)."""
    from h4d.apps.reconstruct import reconstruct_window

    count = min(options.runtime_windows, len(dataset))
    forward = []
    for index in range(count):
        points = T._points(dataset[index], options)
        start = time.perf_counter()
        with torch.no_grad():
            model.decode(model.encode(points), stage=stage)
        forward.append(time.perf_counter() - start)
    fitting = []
    for index in range(min(count, options.runtime_fit_windows)):
        item = dataset[index]
        start = time.perf_counter()
        reconstruct_window(
            model,
            list(item["points"].numpy()),
            np.ones(30, bool),
            stage,
            refine=options.fit,
            n_points=options.n_points,
            known_translation=np.zeros((30, 3)),
            init=options.init,
        )
        fitting.append(time.perf_counter() - start)
    return {
        "forward_s": float(np.median(forward)),
        "forward_windows": count,
        "fitting_s": float(np.median(fitting)),
        "fitting_windows": len(fitting),
    }


def machine() -> dict:
    """Device, threads and the measured fp32 matrix-multiply rate (PROTOCOL.md "Run time")."""
    a, b = torch.randn(1024, 1024), torch.randn(1024, 1024)
    a @ b
    start, reps = time.perf_counter(), 10
    for _ in range(reps):
        a @ b
    gflops = 2 * 1024**3 * reps / (time.perf_counter() - start) / 1e9
    return {
        "device": "cpu",
        "processor": platform.processor() or platform.machine(),
        "threads": torch.get_num_threads(),
        "matmul_gflops": round(gflops, 1),
        "torch": torch.__version__,
    }


def _options(options: T.TaskOptions) -> dict:
    from dataclasses import asdict

    out = asdict(options)
    out.pop("progress")
    return out
