"""Import speed (source frames per second) of `h4d.motion`: read + retarget + resample to 30 fps.

Usage: python benchmarks/bench_motion_import.py [--data ../shared/data] [--trials 01_01 60_01 ...]
"""

from __future__ import annotations

import argparse
import time

from h4d.motion.clips import cmu_trials, default_rest_joints, load_clip


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--data", default=None)
    parser.add_argument("--trials", nargs="*", default=["01_01", "02_05", "60_01", "131_01", "05_01", "102_01"])
    args = parser.parse_args()
    rest = default_rest_joints()
    by_id = {t.trial: t for t in cmu_trials(args.data)}
    total_frames, total_s = 0, 0.0
    for trial in args.trials:
        start = time.perf_counter()
        clip = load_clip(trial, args.data, rest_joints=rest)
        elapsed = time.perf_counter() - start
        src_frames = clip.num_frames  # output frames; source frames from the manifest
        entry = by_id[trial]
        n = _source_frames(entry)
        total_frames += n
        total_s += elapsed
        print(
            f"{trial:7s} {entry.format:8s} {n:6d} frames  {elapsed:6.2f} s  {n / elapsed:8.0f} frames/s  -> {src_frames} at 30 fps"
        )
    print(f"total   {total_frames} frames  {total_s:.2f} s  {total_frames / total_s:.0f} frames/s")


def _source_frames(entry) -> int:
    import csv

    with open(entry.path.parents[2] / "MANIFEST.tsv", newline="") as f:
        for row in csv.DictReader(f, delimiter="\t"):
            if row["trial"] == entry.trial:
                return int(row["frames"])
    raise KeyError(entry.trial)


if __name__ == "__main__":
    main()
