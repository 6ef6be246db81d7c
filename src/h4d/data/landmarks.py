"""Body landmarks: the points a per-frame estimator votes for and a body fit is fitted to.

    ids = surface_landmark_ids(body)            # (S,) vertex ids: 21 keypoints + 2 per part
    marks = landmarks(joints, vertices, ids)    # (..., 24 + S, 3)

Landmark k < 24 is SMPL joint k; the rest are vertices of the naked body: the 21 vertex
keypoints of the evaluation (nose, eyes, ears, toes, heels, finger tips), then for every
one of the 24 parts a vertex on its front and one on its side, half-way along the bone.
Joints alone fix every bone's direction but not its twist about itself (a forearm's
pronation, a thigh's turn); the two off-axis vertices per part fix it, as the marker
layouts of MoSh and the virtual markers of VirtualMarker (CVPR 2023) do.

The rule uses only the template in its T-pose, the joints and the part segmentation, so
it places the same anatomical points on open-smpl, open-smpl-lite or a user's SMPL file.
"""

from __future__ import annotations

import numpy as np
import torch

from h4d.body.joints import NUM_JOINTS, SMPL_JOINT_NAMES, SMPL_PARENTS, VERTEX_KEYPOINT_NAMES
from h4d.data.correspondences import pose_part_ids
from h4d.errors import InputError

MARKERS_PER_PART = 2  # a front and a side vertex of each part
NUM_LANDMARKS = NUM_JOINTS + len(VERTEX_KEYPOINT_NAMES) + MARKERS_PER_PART * NUM_JOINTS  # 93

LANDMARK_NAMES: tuple[str, ...] = (
    SMPL_JOINT_NAMES
    + VERTEX_KEYPOINT_NAMES
    + tuple(f"{name}_{side}" for name in SMPL_JOINT_NAMES for side in ("front", "side"))
)


def _bone_axis(joints: np.ndarray, joint: int) -> np.ndarray:
    """Unit direction of the bone a part hangs on: joint -> mean of its children, or for a
    leaf (head, hands, feet) parent -> joint."""
    children = [k for k, p in enumerate(SMPL_PARENTS) if p == joint]
    if children:
        axis = joints[children].mean(0) - joints[joint]
    else:
        axis = joints[joint] - joints[SMPL_PARENTS[joint]]
    norm = np.linalg.norm(axis)
    return axis / norm if norm > 1e-9 else np.array([0.0, 1.0, 0.0])


def surface_landmark_ids(body) -> torch.Tensor:
    """(21 + 2 * 24,) vertex ids: the body's 21 vertex keypoints, then per part (SMPL's 24
        joints, in order) the vertex furthest to the front and the one furthest to the side (outwards),
        among the part's vertices in the middle half of its length.

        Front is the body's +Z (it faces +Z in the T-pose) made perpendicular to the bone (+Y,
        up, for a bone that points forward: the feet); side is bone x front, turned away from the
    midline. No vertex is picked twice. Deterministic:
        the same body file gives the same ids."""
    template = body.v_template.detach().cpu().double().numpy()
    joints = body.rest_joints().detach().cpu().double().numpy()[0][body.keypoint_joint_ids]
    parts = pose_part_ids(body.segmentation, body.parents, body.keypoint_joint_ids).numpy()
    ids = [int(i) for i in body.keypoint_vertex_ids.cpu().numpy()]
    for joint in range(NUM_JOINTS):
        members = np.flatnonzero(parts == joint)
        if len(members) < 3:
            raise InputError(
                f"body part {SMPL_JOINT_NAMES[joint]} has {len(members)} vertices; landmarks need at least 3 per part"
            )
        axis = _bone_axis(joints, joint)
        front = np.array([0.0, 0.0, 1.0])
        if abs(front @ axis) > 0.8:
            front = np.array([0.0, 1.0, 0.0])
        front = front - (front @ axis) * axis
        front /= np.linalg.norm(front)
        side = np.cross(axis, front)
        centre_x = template[members, 0].mean()
        if abs(centre_x) > 0.02 and side[0] * centre_x < 0:
            side = -side  # outwards, away from the midline: mirror-symmetric left and right
        rel = template[members] - template[members].mean(0)
        along = rel @ axis
        lo, hi = np.quantile(along, [0.25, 0.75])
        middle = members[(along >= lo) & (along <= hi)]
        if len(middle) == 0:
            middle = members
        for direction in (front, side):
            free = middle[~np.isin(middle, ids)]  # distinct landmarks: a shared one fixes less
            free = free if len(free) else middle
            ids.append(int(free[np.argmax(template[free] @ direction)]))
    return torch.as_tensor(ids, dtype=torch.long)


def landmarks(joints: torch.Tensor, vertices: torch.Tensor, surface_ids: torch.Tensor) -> torch.Tensor:
    """joints (..., >=24, 3) and posed naked vertices (..., V, 3) -> landmarks (..., 24 + S, 3)."""
    return torch.cat([joints[..., :NUM_JOINTS, :], vertices[..., surface_ids, :]], dim=-2)


MIRROR_TOLERANCE_M = 0.01  # a reflected landmark this close to its named partner counts as its mirror


def _swapped_side(name: str) -> str:
    for a, b in (("left_", "right_"), ("right_", "left_")):
        if name.startswith(a):
            return b + name[len(a) :]
    return name


def mirror_partners(body, surface_ids: torch.Tensor, tolerance_m: float = MIRROR_TOLERANCE_M) -> torch.Tensor:
    """(24 + S,) for each landmark the index of its mirror partner (left_* <-> right_*, the
    midline's to themselves), or -1 where the partner is not its mirror image on this body:
    the T-pose template's landmark reflected through x = 0 lies further than `tolerance_m`
    from the partner. The joints are always partners (their rule is symmetric); vertex
    landmarks picked one side of the midline, or on a template that is not exactly
    symmetric, may not be. A mirrored frame supervises only the landmarks with a partner."""
    names = LANDMARK_NAMES if len(surface_ids) == len(LANDMARK_NAMES) - NUM_JOINTS else None
    if names is None:
        raise InputError(f"mirror partners need the standard {len(LANDMARK_NAMES) - NUM_JOINTS} surface landmarks")
    index = {name: k for k, name in enumerate(names)}
    partner = torch.as_tensor([index[_swapped_side(name)] for name in names], dtype=torch.long)
    with torch.no_grad():
        rest = body.rest_joints()[0, :NUM_JOINTS]
        marks = landmarks(rest, body.v_template, torch.as_tensor(surface_ids, dtype=torch.long)).double()
    reflected = marks[partner] * torch.tensor([-1.0, 1.0, 1.0], dtype=marks.dtype)
    far = (reflected - marks).norm(dim=-1) > tolerance_m
    far[:NUM_JOINTS] = False
    return torch.where(far, torch.full_like(partner, -1), partner)
