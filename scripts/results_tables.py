"""RESULTS.md's recovery tables from `h4d eval` JSON files (so the tables are never typed).

    python scripts/results_tables.py docs/results/eval_test.json [docs/results/eval_stage1_test.json ...]

Prints one markdown table per split: every checkpoint row of the files (and the mean pose
when a file has it), PVE / MPJPE / PA-MPJPE / acceleration errors / heading / offsets.
"""

from __future__ import annotations

import json
import sys
from collections import defaultdict
from pathlib import Path

COLUMNS = [
    ("pve_mm", "PVE", 1),
    ("mpjpe_mm", "MPJPE", 1),
    ("pa_mpjpe_mm", "PA-MPJPE", 1),
    ("accel_error_mm", "Accel. error", 1),
    ("accel_mm", "Accel. (own)", 1),
]


def label(name: str, row: dict) -> str:
    if name == "mean-pose":
        return "mean training pose, mean shape"
    return f"{name} (step {row.get('step', '?')})"


def main(paths: list[str]) -> None:
    by_split: dict[str, list[tuple[str, dict]]] = defaultdict(list)
    for path in paths:
        data = json.loads(Path(path).read_text())
        for name, row in data["results"].items():
            by_split[data["split"]].append((name, row))
    for split, rows in by_split.items():
        rows.sort(key=lambda r: (r[0] != "mean-pose", r[0]))
        print(f"`{split}` ({rows[0][1].get('windows', '?')} windows):\n")
        print("| model | " + " | ".join(c[1] for c in COLUMNS) + " | heading mean / median | offsets L1 |")
        print("| --- " * (len(COLUMNS) + 3) + "|")
        for name, row in rows:
            cells = [f"{row[k]:.{d}f}" if k in row else "–" for k, _, d in COLUMNS]
            heading = f"{row['heading_deg']:.1f}° / {row['heading_deg_median']:.1f}°" if "heading_deg" in row else "–"
            offsets = f"{row['offsets_mm']:.1f}" if "offsets_mm" in row else "–"
            print(f"| {label(name, row)} | " + " | ".join(cells) + f" | {heading} | {offsets} |")
        print()


if __name__ == "__main__":
    main(sys.argv[1:])
