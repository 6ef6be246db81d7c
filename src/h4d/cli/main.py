"""The `h4d` entry point.

Each command group lives in its own module under `h4d.cli` and exposes
`register(subparsers)`, which adds its parser and sets `func` to a handler taking the
parsed `argparse.Namespace`. Handlers import heavy modules lazily so `--help` is fast.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

# PyTorch's CPU allocator asks for transparent huge pages for large tensors when this is
# set (read once, before the first allocation). Training tensors are hundreds of MB; with
# 4 KiB pages their page faults took ~40 % of a CPU step here (BENCHMARKS.md).
os.environ.setdefault("THP_MEM_ALLOC_ENABLE", "1")

# Module names under h4d.cli, in the order they appear in `h4d --help`.
COMMAND_MODULES = ["run", "apps", "view", "export", "body", "data", "motion", "lmm", "landmarks", "train", "eval"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="h4d", description="H4D: compositional 4D humans (shape, motion, clothing) on an open SMPL-format body."
    )
    from h4d import __version__

    parser.add_argument("--version", action="version", version=f"h4d {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(f"h4d.cli.{name}")
        except ModuleNotFoundError as exc:  # a command group not built yet in this checkout
            if exc.name == f"h4d.cli.{name}":
                continue
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # a refused argument (2, message printed) or --help (0): a code, as for errors
        return exc.code if isinstance(exc.code, int) else 2
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    from h4d.errors import H4DError

    try:
        result = args.func(args)
    except H4DError as exc:
        print(f"h4d: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # Ctrl-C: one line, the shell's code for SIGINT; outputs are written atomically
        print("h4d: interrupted (nothing half-written was kept)", file=sys.stderr)
        return 130
    except OSError as exc:  # the system refused a file operation: say which file and why, no traceback
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"h4d: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    return int(result or 0)


if __name__ == "__main__":
    sys.exit(main())
