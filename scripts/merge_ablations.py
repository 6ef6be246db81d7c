"""Join the ablation tables of several `h4d eval --tasks ablations` runs (one per checkpoint,
e.g. each run as soon as its training stopped) into one folder: benchmark.json, the table
and the noise curve. Rows are scored independently, so the joined table is the one a single
`h4d eval FULL ABL1 ABL2 ... --tasks ablations` would write; every run must be on the same
split with the same options.

    python scripts/merge_ablations.py out/abl/full out/abl/no_motion_comp ... -o docs/results/ablations
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from h4d.errors import InputError
from h4d.eval.report import write_report


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=Path, help="folders written by h4d eval --tasks ablations")
    parser.add_argument("-o", "--out", type=Path, required=True)
    args = parser.parse_args()
    merged = None
    for run in args.runs:
        path = run / "benchmark.json"
        if not path.is_file():
            raise InputError("no benchmark.json here", run)
        results = json.loads(path.read_text())
        if "ablations" not in results:
            raise InputError("not an ablation run (no 'ablations' in its benchmark.json)", path)
        if merged is None:
            merged = results
            continue
        if results["ablations"]["split"] != merged["ablations"]["split"] or results["options"] != merged["options"]:
            raise InputError("a different split or different options than the first run", path)
        merged["ablations"]["rows"].update(results["ablations"]["rows"])
    merged["checkpoint"] = ", ".join(merged["ablations"]["rows"])
    written = write_report(merged, args.out)
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
