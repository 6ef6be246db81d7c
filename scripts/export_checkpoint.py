"""Release copy of a training checkpoint (no optimizer state), optionally with the resume
state beside it so a later run continues the same run exactly:

    python scripts/export_checkpoint.py runs/cpu/stage2/best.pt src/h4d/model/assets/h4d-cpu.pt \
        [--resume checkpoints/h4d-cpu-v1-resume.pt]
    python scripts/export_checkpoint.py --join checkpoints/h4d-cpu-v1.pt checkpoints/h4d-cpu-v1-resume.pt \
        runs/cpu/stage2/last.pt          # then: h4d train ... --out runs/cpu/stage2 --resume
"""

import argparse
import json

from h4d.model.checkpoint import export_model, join_release, split_for_release

parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
parser.add_argument("paths", nargs="+", help="SOURCE TARGET, or with --join: RELEASE RESUME TARGET")
parser.add_argument("--resume", default=None, help="also write the optimizer / RNG / step state here")
parser.add_argument("--join", action="store_true", help="rebuild a full training checkpoint from the two files")
parser.add_argument(
    "--half", action="store_true", help="store the release weights as float16 (where accuracy is unchanged)"
)
args = parser.parse_args()
if args.join:
    if len(args.paths) != 3:
        parser.error("--join takes RELEASE RESUME TARGET")
    print(json.dumps(join_release(*args.paths), indent=2))
elif len(args.paths) != 2:
    parser.error("give SOURCE TARGET")
elif args.resume:
    print(json.dumps(split_for_release(args.paths[0], args.paths[1], args.resume, half=args.half), indent=2))
else:
    print(json.dumps(export_model(*args.paths, half=args.half), indent=2))
