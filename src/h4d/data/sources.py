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

EMBEDDED_MOTION = Path(__file__).parent / "assets" / "embedded_motion.npz"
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
    files = [Path(data_root) / "cmu" / n for n in ("MANIFEST.tsv", "SPLIT.tsv")]
    files += [t.path for t in trials] + [t.asf for t in trials if t.asf is not None]
    return _pack(names, subjects, splits, sources, poses, trans, fps), files


def embedded_clips(fps: float) -> Clips:
    if not EMBEDDED_MOTION.is_file():
        raise InputError("the embedded motion asset is missing; regenerate it with scripts/make_embedded_motion.py",
                         EMBEDDED_MOTION)
    with np.load(EMBEDDED_MOTION) as z:
        if float(z["fps"]) != fps:
            raise InputError(f"the embedded motion is stored at {float(z['fps']):g} fps, {fps:g} requested",
                             EMBEDDED_MOTION)
        o = z["frame_offsets"]
        cut = lambda a: [a[o[i]:o[i + 1]].astype(np.float32) for i in range(len(o) - 1)]  # noqa: E731
        return _pack(list(z["names"]), list(z["subjects"]), list(z["splits"]),
                     [f"embedded/{n}" for n in z["names"]], cut(z["poses"]), cut(z["trans"]), fps)


def _pack(names, subjects, splits, sources, poses, trans, fps) -> Clips:
    lengths = [len(p) for p in poses]
    return Clips(np.array(names), np.array(subjects), np.array(splits), np.array(sources),
                 np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64),
                 np.concatenate(poses).astype(np.float32), np.concatenate(trans).astype(np.float32), float(fps))


def make_identity_table(body, data_root: Path | None) -> Identities:
    """40 identities from seed 0 (32 train, 8 test) with their pose-term basis."""
    try:
        from h4d.clothing.identities import make_identities
        from h4d.clothing.pose_term import build_pose_basis
    except ImportError as exc:
        raise InputError(f"clothed identities need h4d.clothing.identities ({exc})") from exc
    ids = make_identities(IDENTITY_SEED, N_IDENTITIES, N_TRAIN_IDENTITIES, data_root, body)
    import json

    import torch

    betas = np.stack([np.asarray(i.betas, np.float32) for i in ids])
    offsets = np.stack([np.asarray(i.offsets, np.float32) for i in ids])
    with torch.no_grad():
        v_shaped = body.shaped(torch.from_numpy(betas)).numpy()
        rest = body.rest_joints(torch.from_numpy(betas)).numpy()
    seg, weights = body.segmentation.numpy(), body.weights.numpy()
    bases = [build_pose_basis(offsets[k], v_shaped[k], rest[k], seg, weights) for k in range(len(ids))]
    outfit = lambda i: json.dumps(getattr(i, "outfit", None), default=str)  # noqa: E731
    return Identities(
        np.array([str(i.id) for i in ids]), np.array([i.split for i in ids]), np.array([outfit(i) for i in ids]),
        betas, offsets,
        basis_extras(bases),
    )


def gather_inputs(data_root: Path | None, fps: float, body_name: str) -> BuildInputs:
    import torch

    from h4d.body.model import BodyModel

    body = BodyModel.load(body_name)
    with torch.no_grad():
        rest = body.rest_joints().numpy()[0].astype(np.float64)
    if data_root is not None:
        clips, files = cmu_clips(data_root, fps, rest)
        mh = sorted(p for p in (Path(data_root) / "makehuman").rglob("*") if p.is_file())
        source = {"kind": "shared data (CMU mocap + MakeHuman garments)", "data_root": str(data_root),
                  "input_hash": {"cmu": hash_files(files), "makehuman": hash_files(mh)}}
    else:
        clips = embedded_clips(fps)
        source = {"kind": "embedded default (CMU clips shipped in h4d + procedural garments)",
                  "input_hash": {"embedded_motion": hash_files([EMBEDDED_MOTION])}}
    identities = make_identity_table(body, data_root)
    return BuildInputs(clips, identities, body, body_name, ClothingPoseTerm(identities, body), CLOTHING_POSE_TERM, source)
