"""Gather `BuildInputs`: real CMU motion + MakeHuman outfits from the shared data folder,
or, without it, the embedded default (a few CMU clips shipped in the package +
procedural garments)."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
from tqdm import tqdm

from h4d.data.build import BuildInputs
from h4d.data.pose_term import CLOTHING_POSE_TERM, ClothingPoseTerm, basis_extras
from h4d.data.store import Clips, Identities
from h4d.errors import InputError
from h4d.io import load_npz
from h4d.paths import packaged

EMBEDDED_MOTION = packaged("data", "assets", "embedded_motion.npz")
N_IDENTITIES, N_TRAIN_IDENTITIES, IDENTITY_SEED = 40, 32, 0


def hash_files(paths: list[Path]) -> str:
    h = hashlib.sha256()
    for p in sorted(paths):
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def cmu_clips(data_root: Path, fps: float, rest_joints: np.ndarray) -> tuple[Clips, list[Path]]:
    from h4d.motion import cmu_trials, load_clip

    trials = cmu_trials(data_root)
    names, subjects, splits, sources, poses, trans = [], [], [], [], [], []
    for t in tqdm(trials, desc="retarget CMU", unit="clip"):
        clip = load_clip(t.trial, data_root, fps=fps, rest_joints=rest_joints)
        names.append(t.trial), subjects.append(t.subject), splits.append(t.split)
        sources.append(f"cmu/{t.path.relative_to(Path(data_root) / 'cmu')}")
        poses.append(clip.poses), trans.append(clip.trans)
    return _pack(names, subjects, splits, sources, poses, trans, fps), cmu_files(data_root)


def cmu_files(data_root: Path) -> list[Path]:
    """The files a CMU-Open4D build reads from data/cmu (the manifests and every trial)."""
    from h4d.motion import cmu_trials

    trials = cmu_trials(data_root)
    files = [Path(data_root) / "cmu" / n for n in ("MANIFEST.tsv", "SPLIT.tsv")]
    return files + [t.path for t in trials] + [t.asf for t in trials if t.asf is not None]


def source_description(data_root: Path | None) -> dict:
    """What a build is made from, with content hashes of every input file (and, for raw motion,
    the version of the import that retargets it): the manifest's `source`, computable without
    building (so `h4d run` can tell whether a folder is current). The embedded motion is
    retargeted already; its file hash covers the import that made it."""
    if data_root is not None:
        from h4d.motion.clips import IMPORT_VERSION

        mh = sorted(p for p in (Path(data_root) / "makehuman").rglob("*") if p.is_file())
        return {
            "kind": "shared data (CMU mocap + MakeHuman garments)",
            "data_root": str(data_root),
            "input_hash": {"cmu": hash_files(cmu_files(data_root)), "makehuman": hash_files(mh)},
            "motion_import": IMPORT_VERSION,
        }
    embedded = load_npz(EMBEDDED_MOTION, "embedded motion")
    retargeted_to = str(embedded["body"]) if "body" in embedded else "unknown"
    return {
        "kind": "embedded default (CMU clips shipped in h4d + procedural garments)",
        "motion_retargeted_to": retargeted_to,
        "input_hash": {"embedded_motion": hash_files([EMBEDDED_MOTION])},
    }


def embedded_clips(fps: float, path: Path = EMBEDDED_MOTION) -> Clips:
    """The CMU clips shipped in h4d (scripts/make_embedded_motion.py)."""

    if not Path(path).is_file():
        raise InputError(
            "the embedded motion asset is missing; regenerate it with scripts/make_embedded_motion.py", path
        )
    z = load_npz(path, "embedded motion", ("names", "subjects", "splits", "frame_offsets", "poses", "trans", "fps"))
    if float(z["fps"]) != fps:
        raise InputError(f"the embedded motion is stored at {float(z['fps']):g} fps, {fps:g} requested", path)
    o, n = z["frame_offsets"], len(z["names"])
    if (
        z["poses"].ndim != 2
        or z["poses"].shape[1] != 72
        or z["trans"].shape != (len(z["poses"]), 3)
        or o.shape != (n + 1,)
        or o[0] != 0
        or o[-1] != len(z["poses"])
        or np.any(np.diff(o) < 0)
    ):
        raise InputError(
            f"inconsistent shapes: poses {z['poses'].shape}, trans {z['trans'].shape}, "
            f"frame_offsets {o.shape} for {n} clips",
            path,
        )
    cut = lambda a: [a[o[i] : o[i + 1]].astype(np.float32) for i in range(n)]  # noqa: E731
    poses, trans = cut(z["poses"]), cut(z["trans"])
    if not all(np.isfinite(p).all() for p in poses + trans):
        raise InputError("poses or trans contain NaN or infinite values", path)
    return _pack(
        list(z["names"]),
        list(z["subjects"]),
        list(z["splits"]),
        [f"embedded/{n}" for n in z["names"]],
        poses,
        trans,
        fps,
    )


def _pack(names, subjects, splits, sources, poses, trans, fps) -> Clips:
    lengths = [len(p) for p in poses]
    return Clips(
        np.array(names),
        np.array(subjects),
        np.array(splits),
        np.array(sources),
        np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64),
        np.concatenate(poses).astype(np.float32),
        np.concatenate(trans).astype(np.float32),
        float(fps),
    )


def make_identity_table(body, data_root: Path | None) -> Identities:
    """40 identities from seed 0 (32 train, 8 test) with their pose-term basis;
    MakeHuman garments from `data_root`, procedural garments when it is None."""
    import json

    try:
        from h4d.clothing.identities import make_identities
    except ImportError as exc:
        raise InputError(f"clothed identities need h4d.clothing.identities ({exc})") from exc
    ids = make_identities(IDENTITY_SEED, N_IDENTITIES, N_TRAIN_IDENTITIES, data_root, body)
    outfit = lambda i: json.dumps(
        {
            "source": i.source,
            "suit": i.suit,
            "hair": i.hair,  # noqa: E731
            "shoes": i.shoes,
            "hat": i.hat,
        }
    )
    return Identities(
        np.array([str(i.id) for i in ids]),
        np.array([i.split for i in ids]),
        np.array([outfit(i) for i in ids]),
        np.stack([np.asarray(i.betas, np.float32) for i in ids]),
        np.stack([np.asarray(i.offsets, np.float32) for i in ids]),
        basis_extras([i.pose_basis for i in ids]),
    )


def gather_inputs(data_root: Path | None, fps: float, body_name: str) -> BuildInputs:
    import torch

    from h4d.body.model import BodyModel

    body = BodyModel.load(body_name)
    with torch.no_grad():
        rest = body.rest_joints().numpy()[0].astype(np.float64)
    clips = cmu_clips(data_root, fps, rest)[0] if data_root is not None else embedded_clips(fps)
    source = source_description(data_root)
    identities = make_identity_table(body, data_root)
    return BuildInputs(
        clips, identities, body, body_name, ClothingPoseTerm(identities, body), CLOTHING_POSE_TERM, source
    )
