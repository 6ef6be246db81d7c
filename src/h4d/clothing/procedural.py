"""Built-in procedural garments that need no assets (the default when ../shared/data is absent).

Each garment is a region of the body given by its 24-part segmentation, heights and
positions along limbs (u = 0 at a limb's joint, 1 at the next joint), with a thickness
(cm of cloth over the skin) and a looseness that grows the offset towards hems (trouser
legs widen to the ankle, skirts flare below the hip, shirts hang over the belly). The
offset of a covered vertex is its thickness along the body's vertex normal; garments worn
together give the outermost (largest) offset; the field gets the same 1-ring cleanup as
fitted garments (h4d.clothing.offsets).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from h4d.clothing.offsets import _check_faces, _clean_field
from h4d.clothing.surface import vertex_normals
from h4d.errors import InputError

# SMPL parts
PELVIS, L_HIP, R_HIP, SPINE1, L_KNEE, R_KNEE, SPINE2 = 0, 1, 2, 3, 4, 5, 6
L_ANKLE, R_ANKLE, SPINE3, L_FOOT, R_FOOT, NECK = 7, 8, 9, 10, 11, 12
L_COLLAR, R_COLLAR, HEAD, L_SHOULDER, R_SHOULDER, L_ELBOW, R_ELBOW = 13, 14, 15, 16, 17, 18, 19
L_WRIST, R_WRIST = 20, 21
TORSO = (PELVIS, SPINE1, SPINE2, SPINE3, L_COLLAR, R_COLLAR)

KINDS = ("shirt", "longshirt", "trousers", "shorts", "skirt", "dress", "hair", "cap", "shoes")


@dataclass(frozen=True)
class ProceduralGarment:
    kind: str  # one of KINDS
    thickness: float = 0.01  # metres of cloth at the snug parts
    looseness: float = 0.02  # extra metres at the loosest part (hems, skirt bottom)
    length: float = 1.0  # fraction of the limb covered (sleeves, legs), skirt length in metres / 0.6
    params: dict = field(default_factory=dict)


def procedural_offsets(
    v_shaped: np.ndarray,
    faces: np.ndarray,
    segmentation: np.ndarray,
    rest_joints: np.ndarray,
    garments: list[ProceduralGarment],
    smooth_iters: int = 3,
) -> tuple[np.ndarray, np.ndarray]:
    """Offsets (V,3) float32 and covered mask (V,) for procedural garments on a canonical body."""
    v = np.asarray(v_shaped, np.float64)
    num_vertices = v.shape[0]
    if v.ndim != 2 or v.shape[1] != 3 or np.shape(segmentation) != (num_vertices,) or np.shape(rest_joints) != (24, 3):
        raise InputError(
            f"need v_shaped (V,3), segmentation (V,), rest_joints (24,3); got {v.shape}, "
            f"{np.shape(segmentation)}, {np.shape(rest_joints)}"
        )
    faces = np.asarray(faces, np.int64)
    _check_faces(faces, num_vertices, "body")
    seg = np.asarray(segmentation)
    j = np.asarray(rest_joints, np.float64)
    depth = np.zeros(num_vertices)
    for g in garments:
        if g.kind not in KINDS:
            raise InputError(f"unknown procedural garment kind {g.kind!r} (known: {', '.join(KINDS)})")
        depth = np.maximum(depth, _garment_depth(g, v, seg, j))
    depth, covered = _clean_field(depth, depth > 0, np.asarray(faces, np.int64), num_vertices, smooth_iters)
    offsets = depth[:, None] * vertex_normals(v, np.asarray(faces, np.int64))
    return offsets.astype(np.float32), covered


def _along(v: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Position u of vertices along the segment a -> b (0 at a, 1 at b)."""
    d = b - a
    return (v - a) @ d / (d @ d)


def _limb(v, seg, j, parts_joints, length) -> tuple[np.ndarray, np.ndarray]:
    """Mask and u along a limb chain [(part, joint, next_joint), ...]; u runs 0..len(chain)."""
    mask = np.zeros(len(v), bool)
    u = np.zeros(len(v))
    for i, (part, a, b) in enumerate(parts_joints):
        sel = seg == part
        ui = np.clip(_along(v[sel], j[a], j[b]), 0.0, 1.0) + i
        u[sel] = ui
        mask[sel] = ui <= length * len(parts_joints)
    return mask, u / len(parts_joints)


def _garment_depth(g: ProceduralGarment, v, seg, j) -> np.ndarray:
    depth = np.zeros(len(v))
    y = v[:, 1]
    pelvis_y = j[PELVIS, 1]
    arms = [
        [(L_SHOULDER, L_SHOULDER, L_ELBOW), (L_ELBOW, L_ELBOW, L_WRIST)],
        [(R_SHOULDER, R_SHOULDER, R_ELBOW), (R_ELBOW, R_ELBOW, R_WRIST)],
    ]
    legs = [[(L_HIP, L_HIP, L_KNEE), (L_KNEE, L_KNEE, L_ANKLE)], [(R_HIP, R_HIP, R_KNEE), (R_KNEE, R_KNEE, R_ANKLE)]]
    if g.kind in ("shirt", "longshirt", "dress"):
        hem_y = pelvis_y - 0.04 if g.kind != "dress" else -np.inf
        torso = np.isin(seg, TORSO) & (y >= hem_y)
        # belly/back hang: looser towards the hem
        top_y = j[NECK, 1]
        hang = np.clip((top_y - y) / max(top_y - pelvis_y, 1e-6), 0, 1)
        depth[torso] = g.thickness + 0.5 * g.looseness * hang[torso]
        neck = (seg == NECK) & (y <= j[NECK, 1] - 0.0)
        depth[neck] = g.thickness * 0.6
        sleeve = 1.0 if g.kind == "longshirt" else 0.5 * g.length if g.kind == "shirt" else 0.25
        for chain in arms:
            m, u = _limb(v, seg, j, chain, sleeve)
            # sleeves stay moderate even on a flared dress
            depth[m] = np.maximum(depth[m], g.thickness + min(g.looseness, 0.02) * u[m] / max(sleeve, 1e-6))
    if g.kind in ("trousers", "shorts"):
        waist = np.isin(seg, (PELVIS, SPINE1)) & (y <= pelvis_y + 0.08)
        depth[waist] = g.thickness
        leg_len = g.length if g.kind == "trousers" else 0.3 * g.length
        for chain in legs:
            m, u = _limb(v, seg, j, chain, leg_len)
            depth[m] = np.maximum(depth[m], g.thickness + g.looseness * (u[m] / max(leg_len, 1e-6)) ** 2)
    if g.kind in ("skirt", "dress"):
        waist_y = pelvis_y + 0.06
        drop = 0.6 * g.length  # metres below the waist
        region = np.isin(seg, (PELVIS, SPINE1, L_HIP, R_HIP, L_KNEE, R_KNEE)) & (y <= waist_y) & (y >= waist_y - drop)
        flare = np.clip((waist_y - y) / drop, 0, 1)
        depth[region] = np.maximum(depth[region], g.thickness + g.looseness * flare[region])
    if g.kind in ("hair", "cap"):
        head = j[HEAD]
        front = v[:, 2] - head[2]
        top = y - head[1]
        # scalp: above the brow line, and the back of the head down to the nape for hair
        nape = -0.06 if g.kind == "hair" else 0.0
        scalp = (seg == HEAD) & ((top > 0.045) | ((front < -0.01) & (top > nape)))
        rise = np.clip((top - 0.04) / 0.12, 0, 1)
        depth[scalp] = g.thickness + g.looseness * rise[scalp]
    if g.kind == "shoes":
        feet = np.isin(seg, (L_ANKLE, R_ANKLE, L_FOOT, R_FOOT))
        ankle_y = j[[L_ANKLE, R_ANKLE], 1].mean()
        feet &= y <= ankle_y + 0.02
        depth[feet] = g.thickness
    return depth
