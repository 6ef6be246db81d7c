"""Clothed identities (PROTOCOL.md "Identities"): body shape beta + outfit -> canonical offsets.

    ids = make_identities(seed=0, n=40, n_train=32, data_root="../shared/data", body=body)
    offsets_t = identity.offsets_for(pose (T,72))  # (T, V, 3), pose-dependent term included

With the MakeHuman assets (`<data_root>/makehuman`), each identity wears one suit, one hair
style and optionally shoes and a hat, fitted to the hm08 companion mesh shaped by beta
(h4d.body.makehuman) and turned into offsets on the body (h4d.clothing.offsets). Without
them (data_root None or absent) the outfits are the built-in procedural ones
(h4d.clothing.procedural) with jittered thickness and looseness. Test identities use only
held-out assets, train identities never use them. They are stored in a dataset folder's
identities.npz by h4d.data.store (the one format of that file). Suits and hair follow the body's
gender as read from beta (h4d.clothing.gender).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from h4d.body.joints import NUM_BETAS
from h4d.clothing import assets as A
from h4d.clothing.gender import is_feminine, shape_basis_key
from h4d.clothing.mhclo import Proxy, fit_proxy, load_proxy
from h4d.clothing.offsets import GarmentMesh, garment_offsets
from h4d.clothing.pose_term import PoseTermBasis, build_pose_basis, pose_offsets
from h4d.clothing.procedural import ProceduralGarment, procedural_offsets
from h4d.errors import InputError

SHOES_PROB = 0.6
HAT_PROB = 0.2


@dataclass
class Identity:
    id: str  # "train_00", "test_03"
    split: str  # "train" | "test"
    betas: np.ndarray  # (10,) float32
    suit: str
    hair: str
    shoes: str | None
    hat: str | None
    source: str  # "makehuman" | "procedural"
    offsets: np.ndarray  # (V, 3) float32 canonical clothing offsets
    covered: np.ndarray  # (V,) bool
    pose_basis: PoseTermBasis = field(repr=False)

    @property
    def outfit(self) -> tuple[str, ...]:
        return tuple(x for x in (self.suit, self.hair, self.shoes, self.hat) if x)

    def offsets_for(self, pose: torch.Tensor) -> torch.Tensor:
        """pose (T, 72) -> canonical offsets (T, V, 3) with the pose-dependent term."""
        return pose_offsets(torch.as_tensor(self.offsets, dtype=pose.dtype), pose, self.pose_basis)


@dataclass(frozen=True)
class OutfitChoice:
    suit: str
    hair: str
    shoes: str | None
    hat: str | None


def split_catalogue(split: str, source: str, feminine: bool) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(suits, hair) an identity of this split may wear."""
    if source == "makehuman":
        suits = A.MH_SUITS_FEMALE if feminine else A.MH_SUITS_MALE
        hair = A.MH_HAIR_FEMALE if feminine else A.MH_HAIR_MALE
        held_suits, held_hair = A.HELD_OUT_SUITS, A.HELD_OUT_HAIR
    else:
        suits = tuple(s for s in A.PROC_SUITS if feminine or s not in A.PROC_FEMININE_ONLY)
        hair = tuple(A.PROC_HAIR)
        held_suits, held_hair = A.PROC_HELD_OUT_SUITS, A.PROC_HELD_OUT_HAIR
    if split == "test":
        suits = tuple(s for s in suits if s in held_suits) or tuple(held_suits)
        hair = tuple(h for h in hair if h in held_hair) or tuple(held_hair)
    else:
        suits = tuple(s for s in suits if s not in held_suits)
        hair = tuple(h for h in hair if h not in held_hair)
    return suits, hair


def choose_outfit(rng: np.random.Generator, split: str, source: str, feminine: bool) -> OutfitChoice:
    suits, hair = split_catalogue(split, source, feminine)
    shoes_pool = A.MH_SHOES if source == "makehuman" else tuple(A.PROC_SHOES)
    hats_pool = A.MH_HATS if source == "makehuman" else tuple(A.PROC_HATS)
    suit = suits[rng.integers(len(suits))]
    hair_name = hair[rng.integers(len(hair))]
    shoes = shoes_pool[rng.integers(len(shoes_pool))] if rng.random() < SHOES_PROB else None
    hat = hats_pool[rng.integers(len(hats_pool))] if rng.random() < HAT_PROB else None
    return OutfitChoice(suit, hair_name, shoes, hat)


def make_identities(
    seed: int = 0,
    n: int = 40,
    n_train: int = 32,
    data_root: str | Path | None = A.DEFAULT_DATA_ROOT,
    body=None,
    mh_body=None,
    progress: bool = True,
) -> list[Identity]:
    """`n` identities, the first `n_train` train, the rest test. Deterministic in `seed`.

    `body`: h4d.body.model.BodyModel (default open-smpl); `mh_body`: its MakeHuman
    companion (default `MakehumanBody.load(body.name)`, only needed with the assets)."""
    if not 0 <= n_train <= n or n <= 0:
        raise InputError(f"need 0 <= n_train <= n and n > 0, got n={n}, n_train={n_train}")
    if body is None:
        from h4d.body.model import BodyModel

        body = BodyModel.load("open-smpl")
    root = A.resolve_data_root(data_root)
    if root is None and data_root is not None and Path(data_root) != Path(A.DEFAULT_DATA_ROOT):
        # only the default location may be absent (then the built-in garments are used)
        raise InputError("no makehuman/ folder in the data root given", data_root)
    source = "makehuman" if root is not None else "procedural"
    if mh_body is None:
        from h4d.body.makehuman import MakehumanBody

        try:
            mh_body = MakehumanBody.load(body.name)
        except InputError:
            if source == "makehuman":
                raise
            mh_body = None  # procedural garments do not need it; gender then comes from a coin
    basis_key = None if mh_body is None else shape_basis_key(mh_body.shapedirs)
    # betas ~ N(0, I); test identities draw theirs from a different stream
    train_rng = np.random.default_rng([seed, 0])
    test_rng = np.random.default_rng([seed, 1])
    proxies: dict[str, Proxy] = {}
    out: list[Identity] = []
    for i in tqdm(range(n), desc="identities", disable=not progress):
        split = "train" if i < n_train else "test"
        rng = train_rng if split == "train" else test_rng
        betas = rng.standard_normal(NUM_BETAS).astype(np.float32)
        feminine = is_feminine(betas, float(rng.random()), basis_key)
        outfit = choose_outfit(rng, split, source, feminine)
        jitter = rng.uniform(0.8, 1.25, size=2)  # thickness, looseness (procedural only)
        number = i if split == "train" else i - n_train
        out.append(
            build_identity(f"{split}_{number:02d}", split, betas, outfit, body, source, root, mh_body, proxies, jitter)
        )
    return out


def build_identity(
    ident: str,
    split: str,
    betas: np.ndarray,
    outfit: OutfitChoice,
    body,
    source: str,
    root: Path | None,
    mh_body,
    proxies: dict[str, Proxy],
    jitter: np.ndarray,
) -> Identity:
    """Dress one body shape: offsets, coverage and the pose-term basis."""
    betas_t = torch.as_tensor(betas, dtype=torch.float32)[None]
    with torch.no_grad():
        v_shaped = body.shaped(betas_t)[0].double().numpy()
        joints = body.rest_joints(betas_t)[0].double().numpy()
    faces = body.faces.numpy()
    seg = body.segmentation.numpy()
    kinds = {outfit.suit: "suit", outfit.hair: "hair", outfit.shoes: "shoes", outfit.hat: "hat"}
    names = [x for x in (outfit.suit, outfit.hair, outfit.shoes, outfit.hat) if x]
    if source == "makehuman":
        mh_vertices = mh_body.shaped(betas.astype(np.float64))
        garments = []
        for name in names:
            if name not in proxies:
                proxies[name] = load_proxy(root / "makehuman" / A.MH_FILES[name])
            p = proxies[name]
            garments.append(GarmentMesh(name, kinds[name], fit_proxy(p, mh_vertices), p.faces))
        field_ = garment_offsets(v_shaped, faces, garments)
        offsets, covered = field_.offsets, field_.covered
    else:
        catalogue = {**A.PROC_SUITS, **A.PROC_HAIR, **A.PROC_SHOES, **A.PROC_HATS}
        pieces = [
            ProceduralGarment(g.kind, g.thickness * jitter[0], g.looseness * jitter[1], g.length, g.params)
            for name in names
            for g in catalogue[name]
        ]
        offsets, covered = procedural_offsets(v_shaped, faces, seg, joints, pieces)
    basis = build_pose_basis(offsets, v_shaped, joints, seg, body.weights.numpy())
    return Identity(
        ident,
        split,
        betas.astype(np.float32),
        outfit.suit,
        outfit.hair,
        outfit.shoes,
        outfit.hat,
        source,
        offsets.astype(np.float32),
        covered,
        basis,
    )


# ---------------------------------------------------------------------- files
