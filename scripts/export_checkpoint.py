"""Release copy of a training checkpoint (no optimizer state):

    python scripts/export_checkpoint.py runs/cpu/stage2/best.pt checkpoints/h4d-cpu.pt
"""

import argparse
import json

from h4d.model.checkpoint import export_model

parser = argparse.ArgumentParser(description=__doc__)
parser.add_argument("source")
parser.add_argument("target")
args = parser.parse_args()
print(json.dumps(export_model(args.source, args.target), indent=2))
