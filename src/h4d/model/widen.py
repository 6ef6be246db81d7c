"""Function-preserving widening: warm-start a wider network from a trained narrower one.

A unit added to a layer keeps its fresh initialisation on the way in, and every weight that
reads it on the way out starts at zero, so the widened network computes exactly the trained
function at step 0 and the new units start learning from there (Net2Net's idea, with zero
rather than split outgoing weights). Which input columns of a weight are which earlier
units is architecture knowledge: `input_segments` of the module that owns them says it.
"""

from __future__ import annotations

import torch

# One input segment of a weight: (width in the stored network, width in the new network).
# A weight's input is the concatenation of its segments in order.
Segments = list[tuple[int, int]]


def widen_tensor(stored: torch.Tensor, fresh: torch.Tensor, segments: Segments | None = None) -> torch.Tensor:
    """The new tensor for one parameter: `fresh` (the new network's initialisation, at least
    as large in every dimension) with the stored values in its leading output rows and, for a
    weight, the stored input columns moved to their segments' new offsets; input columns that
    read new units are zero in every row."""
    if stored.ndim != fresh.ndim or any(s > f for s, f in zip(stored.shape, fresh.shape)):
        raise ValueError(f"cannot widen {tuple(stored.shape)} into {tuple(fresh.shape)}")
    out = fresh.detach().clone()
    rows = stored.shape[0]
    if stored.ndim == 1:
        out[:rows] = stored
        return out
    if stored.ndim != 2:
        raise ValueError(f"only vectors and matrices widen, got {tuple(stored.shape)}")
    segments = segments or [(stored.shape[1], fresh.shape[1])]
    if sum(s for s, _ in segments) != stored.shape[1] or sum(n for _, n in segments) != fresh.shape[1]:
        raise ValueError(f"input segments {segments} do not cover {tuple(stored.shape)} -> {tuple(fresh.shape)}")
    old_at = new_at = 0
    for old_width, new_width in segments:
        if old_width > new_width:
            raise ValueError(f"input segment shrinks ({old_width} -> {new_width})")
        out[:, new_at + old_width : new_at + new_width] = 0.0  # nobody reads a new unit yet
        out[:rows, new_at : new_at + old_width] = stored[:, old_at : old_at + old_width]
        old_at, new_at = old_at + old_width, new_at + new_width
    return out


def widen_state(
    stored: dict[str, torch.Tensor], fresh: dict[str, torch.Tensor], segments: dict[str, Segments]
) -> dict[str, torch.Tensor]:
    """The widened tensors of every parameter present in both states whose shape grew
    (name -> tensor); `segments` names the weights whose input is a concatenation."""
    widened = {}
    for name, tensor in stored.items():
        if name not in fresh or tuple(tensor.shape) == tuple(fresh[name].shape):
            continue
        try:
            widened[name] = widen_tensor(tensor.to(fresh[name].dtype), fresh[name], segments.get(name))
        except ValueError as exc:
            raise ValueError(f"{name}: {exc}") from None
    return widened


def deepen_layers(
    stored: dict[str, torch.Tensor], prefix: str, stored_layers: int, new_layers: int, hidden: int
) -> dict[str, torch.Tensor]:
    """Function-preserving deepening of a ShallowPointNet's per-point layers (stored under
    `prefix`, e.g. "...frame_pointnet.layers."): layer i < stored_layers - 1 keeps its index,
    the stored last layer becomes the new last one, and every layer in between starts as the
    identity on its input's feature half, [I | 0] with zero bias. Those layers read ReLU
    outputs (>= 0) and pass them on unchanged, and the ReLU after them is then a no-op, so
    the deepened network computes exactly the stored function (name -> tensor of the new
    network's layers)."""
    if stored_layers < 2 or new_layers <= stored_layers:
        raise ValueError(f"can only deepen from >= 2 layers to more ({stored_layers} -> {new_layers})")
    deepened = {}
    for i in range(stored_layers - 1):
        for kind in ("weight", "bias"):
            deepened[f"{prefix}{i}.{kind}"] = stored[f"{prefix}{i}.{kind}"]
    last = stored_layers - 1
    weight = stored[f"{prefix}{last}.weight"]
    if weight.shape[1] != 2 * hidden:
        raise ValueError(f"{prefix}{last}.weight reads {weight.shape[1]} features, not 2 x {hidden}")
    for i in range(last, new_layers - 1):
        identity = torch.zeros(hidden, 2 * hidden, dtype=weight.dtype)
        identity[:, :hidden] = torch.eye(hidden, dtype=weight.dtype)
        deepened[f"{prefix}{i}.weight"] = identity
        deepened[f"{prefix}{i}.bias"] = torch.zeros(hidden, dtype=weight.dtype)
    deepened[f"{prefix}{new_layers - 1}.weight"] = weight
    deepened[f"{prefix}{new_layers - 1}.bias"] = stored[f"{prefix}{last}.bias"]
    return deepened
