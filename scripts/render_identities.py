"""Render dressed identities in a few poses to PNGs (docs/identities/).

python scripts/render_identities.py --out docs/identities [--data-root ../shared/data] [--n 6]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from h4d.viz.gallery import render_identities, render_pose_term


def main(argv: list[str] | None = None) -> None:
    from h4d.body.model import BodyModel
    from h4d.clothing.identities import make_identities

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/identities")
    ap.add_argument("--data-root", default="../shared/data", help="folder with makehuman/; 'none' for procedural")
    ap.add_argument("--n", type=int, default=40, help="identities to build (seed 0); renders --show of them")
    ap.add_argument(
        "--show", default="3,0,1,2,32,33", help="indices of identities to render (first two: pose term too)"
    )
    args = ap.parse_args(argv)
    body = BodyModel.load("open-smpl")
    data_root = None if args.data_root.lower() == "none" else args.data_root
    ids = make_identities(seed=0, n=args.n, n_train=min(32, args.n), data_root=data_root, body=body)
    show = [ids[int(i)] for i in args.show.split(",") if int(i) < len(ids)]
    for p in render_identities(show, body, args.out):
        print(p)
    for ident in show[:2]:
        print(render_pose_term(ident, body, Path(args.out) / f"pose_term_{ident.id}.png"))
    if data_root is not None:  # the built-in fallback too, for comparison
        proc = make_identities(seed=0, n=2, n_train=1, data_root=None, body=body, progress=False)
        for ident in proc:
            ident.id = f"procedural_{ident.id}"
        for p in render_identities(proc, body, args.out):
            print(p)


if __name__ == "__main__":
    main()
