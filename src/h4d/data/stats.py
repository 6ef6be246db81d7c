"""`h4d data stats DIR`: clips, frames, windows and hours of motion per split."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from h4d.data import store


def dataset_stats(root: Path) -> dict:
    root = Path(root)
    manifest = store.load_manifest(root)
    clips = store.load_clips(root)
    windows = store.load_windows(root)
    lengths = np.diff(clips.frame_offsets)
    per_split = {}
    for split in ("train", "test", "novel"):
        mask = clips.splits == split
        frames = int(lengths[mask].sum())
        per_split[split] = {"clips": int(mask.sum()), "frames": frames, "hours": round(frames / clips.fps / 3600, 4)}
    ids = store.load_identities(root)
    return {
        "root": str(root),
        "fps": clips.fps,
        "source": manifest.get("source", {}).get("kind"),
        "motion": per_split,
        "total_hours": round(float(lengths.sum()) / clips.fps / 3600, 4),
        "identities": {s: int((ids.splits == s).sum()) for s in ("train", "test")},
        "windows": {k: int(len(v)) for k, v in windows.items() if "." not in k},
        "stored_points_mb": round(sum(p.stat().st_size for p in (root / "points").glob("*.npy")) / 2**20, 1),
    }


def format_stats(stats: dict) -> str:
    lines = [f"{stats['root']}  ({stats['source']}, {stats['fps']:g} fps)"]
    for split, s in stats["motion"].items():
        lines.append(f"  motion {split:6s} {s['clips']:4d} clips {s['frames']:8d} frames {s['hours']:8.3f} h")
    lines.append(f"  total {stats['total_hours']:.3f} h of motion")
    lines.append("  identities " + ", ".join(f"{k} {v}" for k, v in stats["identities"].items()))
    lines.append("  windows    " + ", ".join(f"{k} {v}" for k, v in stats["windows"].items()))
    lines.append(f"  stored evaluation points {stats['stored_points_mb']} MB")
    return "\n".join(lines)
