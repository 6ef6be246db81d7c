"""Limbs recombined across training frames: new per-frame poses from the same motions.

    chains = limb_chains(body.parents)                 # 5 joint sets: legs, arms, head
    poses = recombine_limbs(poses, donors, take, chains)

The 60 training clips hold a few thousand distinct poses; a per-frame estimator that sees
only those learns their combinations of arm, leg and head poses as much as the limbs
themselves, and on a new motion it meets new combinations. Recombining gives it more: a
frame keeps its root and spine and takes some of its limbs' local rotations from another
training frame. Every joint's rotation is one that a training frame really had (so every
joint stays inside the training poses' range); only the combination is new. A limb from
another frame can touch or pass through the trunk now and then, as in any pose sampler
without collision checks.
"""

from __future__ import annotations

import numpy as np
import torch

from h4d.errors import InputError

LIMB_ROOTS = (1, 2, 13, 14, 12)  # SMPL joints: left hip, right hip, left collar, right collar, neck


def limb_chains(parents: tuple[int, ...] | list[int], roots: tuple[int, ...] = LIMB_ROOTS) -> list[np.ndarray]:
    """Each root's joint with every joint below it (sorted joint indices), one array per root.
    The chains must not overlap (a root below another root's chain would be taken twice)."""
    parents = [int(p) for p in parents]
    if max(roots) >= len(parents) or min(roots) < 1:
        raise InputError(f"limb roots {roots} are not non-root joints of a {len(parents)}-joint body")
    chains, seen = [], set()
    for root in roots:
        chain = [root]
        for joint in range(len(parents)):  # parents precede their children
            if parents[joint] in chain and joint not in chain:
                chain.append(joint)
        if seen & set(chain):
            raise InputError(f"limb chains overlap at joints {sorted(seen & set(chain))}")
        seen |= set(chain)
        chains.append(np.array(sorted(chain), dtype=np.int64))
    return chains


def recombine_limbs(
    poses: torch.Tensor, donors: torch.Tensor, take: torch.Tensor, chains: list[np.ndarray]
) -> torch.Tensor:
    """poses (K, 3J) axis-angle; donors (K, C, 3J): for each frame a donor pose per chain;
    take (K, C) bool: which chains come from their donor. Returns the new poses (K, 3J): the
    joints of a taken chain carry the donor's local rotations, every other joint (the root
    included) its own."""
    k, c = take.shape
    if donors.shape[:2] != (k, c) or donors.shape[2] != poses.shape[1] or poses.shape[0] != k or len(chains) != c:
        raise InputError(
            f"recombine_limbs needs poses (K, 3J), donors (K, C, 3J), take (K, C) and C chains; got "
            f"{tuple(poses.shape)}, {tuple(donors.shape)}, {tuple(take.shape)} and {len(chains)} chains"
        )
    joints = poses.shape[1] // 3
    out = poses.reshape(k, joints, 3).clone()
    for index, chain in enumerate(chains):
        rows = take[:, index]
        chain_t = torch.as_tensor(chain)
        donor = donors[:, index].reshape(k, joints, 3)
        out[rows.nonzero()[:, 0][:, None], chain_t[None, :]] = donor[rows][:, chain_t]
    return out.reshape(k, joints * 3)
