"""A dense per-frame landmark estimator: every point votes for every landmark.

    net = LandmarkNet(LandmarkNetConfig(), num_landmarks=93)
    out = net(points)            # points (M, N, 3), one frame each, translation removed
    out.landmarks (M, L, 3), out.spread (M, L) metres, out.offsets (M, N, L, 3), out.weights (M, N, L)

PointNet's segmentation design: a per-point MLP, a max-pooled frame descriptor given back
to every point, and a per-point head. The head gives, for each point i and landmark l,
an offset o_il and a weight logit; landmark l is the softmax-weighted mean of the votes
p_i + o_il over the points (Hough-style voting, as in VoteNet). Every point is supervised
for every landmark, so a frame gives N x L targets instead of one pooled regression.
`spread` is the weighted RMS distance of the votes from their mean: a vote that the points
agree on is tight, and the body fit trusts it more.

The network sees the frame centred on its point mean (so a translation of the input moves
the output exactly) and returns landmarks in the input's coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import torch
from torch import nn
from torch.nn import functional as F

from h4d.errors import InputError


@dataclass
class LandmarkNetConfig:
    point_widths: tuple[int, ...] = (64, 128)  # per-point MLP before the pool
    global_width: int = 256  # width of the max-pooled frame descriptor
    head_widths: tuple[int, ...] = (256, 128)  # per-point head on [point features, descriptor]
    # Local geometry (EdgeConv, DGCNN): the first layer reads each point with its `local_k`
    # nearest neighbours' offsets, max over them (0 = the plain PointNet layer); the surface's
    # local shape (a nose, a heel, the palm) tells front from back where coordinates alone do not.
    local_k: int = 0

    def __post_init__(self) -> None:
        self.point_widths = tuple(int(w) for w in self.point_widths)
        self.head_widths = tuple(int(w) for w in self.head_widths)
        if (
            not self.point_widths
            or not self.head_widths
            or min(self.point_widths + self.head_widths) < 1
            or self.global_width < 1
        ):
            raise InputError("landmark net widths must be positive and non-empty")
        if self.local_k < 0:
            raise InputError(f"landmark net local_k must be >= 0, got {self.local_k}")


class LandmarkVotes(NamedTuple):
    landmarks: torch.Tensor  # (M, L, 3)
    spread: torch.Tensor  # (M, L) weighted RMS of the votes about the landmark, metres
    offsets: torch.Tensor  # (M, N, L, 3) each point's vote minus the point
    weights: torch.Tensor  # (M, N, L) softmax over the points
    log_weights: torch.Tensor  # (M, N, L) their logarithms (log-softmax, for the weight loss)


class LandmarkNet(nn.Module):
    def __init__(self, config: LandmarkNetConfig, num_landmarks: int):
        super().__init__()
        self.config = config
        self.num_landmarks = int(num_landmarks)
        widths = (6 if config.local_k else 3, *config.point_widths)
        self.point_layers = nn.ModuleList(nn.Linear(a, b) for a, b in zip(widths[:-1], widths[1:]))
        self.to_global = nn.Linear(widths[-1], config.global_width)
        # the head's first layer on cat([every point layer's output, pooled descriptor]),
        # as one matmul per part: the descriptor's part is one row per frame
        self.head_from_points = nn.ModuleList(
            nn.Linear(w, config.head_widths[0], bias=False) for w in config.point_widths
        )
        self.head_from_global = nn.Linear(config.global_width, config.head_widths[0])
        hw = config.head_widths
        self.head_layers = nn.ModuleList(nn.Linear(a, b) for a, b in zip(hw[:-1], hw[1:]))
        self.out = nn.Linear(hw[-1], 4 * self.num_landmarks)
        with torch.no_grad():  # start with small votes and even weights: every landmark at the mean
            self.out.weight.mul_(0.1)
            self.out.bias.zero_()

    def forward(self, points: torch.Tensor) -> LandmarkVotes:
        if points.ndim != 3 or points.shape[-1] != 3 or points.shape[1] < 1:
            raise InputError(f"landmark net input must be (M, N, 3) with N >= 1, got {tuple(points.shape)}")
        centre = points.mean(dim=1, keepdim=True)
        x = points - centre
        features = []
        for index, layer in enumerate(self.point_layers):
            if index == 0 and self.config.local_k:
                x = self._edge_layer(layer, x)
            else:
                x = F.relu(layer(x))
            features.append(x)
        pooled = F.relu(self.to_global(x)).max(dim=1, keepdim=True).values  # (M, 1, G)
        h = self.head_from_global(pooled)
        for layer, f in zip(self.head_from_points, features):
            h = h + layer(f)
        h = F.relu(h)
        for layer in self.head_layers:
            h = F.relu(layer(h))
        out = self.out(h).reshape(*points.shape[:2], self.num_landmarks, 4)  # (M, N, L, 4)
        offsets, logits = out[..., :3], out[..., 3]
        log_weights = torch.log_softmax(logits, dim=1)  # over the points
        weights = log_weights.exp()
        # sum_i w_il (p_i + o_il): the points' part as one batched matmul
        marks = weights.transpose(1, 2) @ points + (weights[..., None] * offsets).sum(1)  # (M, L, 3)
        with torch.no_grad():  # a confidence for the fit, not a training signal
            votes = points[:, :, None, :] + offsets
            spread = (weights * (votes - marks[:, None]).square().sum(-1)).sum(1).clamp_min(1e-12).sqrt()
        return LandmarkVotes(marks, spread, offsets, weights, log_weights)

    def _edge_layer(self, layer: nn.Linear, x: torch.Tensor) -> torch.Tensor:
        """max over the k nearest neighbours j of relu(W [x_i, x_j - x_i]): (M, N, 3) -> (M, N, C).
        W [x_i, x_j - x_i] = W_a x_i + W_b (x_j - x_i), and the max commutes with the x_i term."""
        k = min(self.config.local_k, x.shape[1])
        with torch.no_grad():
            neighbours = torch.cdist(x, x).topk(k, dim=-1, largest=False).indices  # (M, N, k)
        rows = torch.arange(x.shape[0], device=x.device)[:, None, None]
        edges = x[rows, neighbours] - x[:, :, None]  # (M, N, k, 3)
        own = F.linear(x, layer.weight[:, :3], layer.bias)  # (M, N, C)
        local = F.linear(edges, layer.weight[:, 3:]).max(dim=2).values  # relu is monotone: max first
        return F.relu(own + local)

    def widened_state(self, stored_state: dict[str, torch.Tensor], stored: LandmarkNetConfig) -> dict:
        """A trained narrower estimator's weights as this network's state, computing exactly the
        stored function (h4d.model.widen: the new units start with zero outgoing weights and
        learn from there). Every layer reads one block, so no layer needs input segments.
        Raises InputError when the two differ in anything but widths that grew."""
        from h4d.model.widen import widen_state

        new = self.config
        same_layout = (
            len(stored.point_widths) == len(new.point_widths)
            and len(stored.head_widths) == len(new.head_widths)
            and stored.local_k == new.local_k
        )
        grown = all(
            a <= b
            for a, b in zip(
                (*stored.point_widths, stored.global_width, *stored.head_widths),
                (*new.point_widths, new.global_width, *new.head_widths),
            )
        )
        if not (same_layout and grown):
            raise InputError(f"cannot widen a landmark net {stored} into {new}: only widths may grow")
        fresh = self.state_dict()
        if set(stored_state) != set(fresh):
            raise InputError("the stored landmark net has other layers than this one")
        try:
            widened = widen_state(stored_state, fresh, {})
        except ValueError as error:
            raise InputError(f"cannot widen the stored landmark net: {error}") from None
        return {name: widened.get(name, tensor) for name, tensor in stored_state.items()}

    def macs_per_point(self) -> int:
        """Multiply-accumulates of one point's forward pass (the pooled row per frame aside)."""
        linear = [*self.point_layers, self.to_global, *self.head_from_points, *self.head_layers, self.out]
        edges = (self.config.local_k - 1) * 3 * self.point_layers[0].out_features if self.config.local_k else 0
        return sum(layer.in_features * layer.out_features for layer in linear) + edges + 4 * self.num_landmarks


def landmark_loss(
    votes: LandmarkVotes,
    points: torch.Tensor,
    target: torch.Tensor,
    dense_weight: float = 1.0,
    sigma_m: float = 0.1,
    nearest: int = 32,
    weight_loss: float = 0.0,
    mask: torch.Tensor | None = None,
) -> tuple[torch.Tensor, dict[str, float]]:
    """Mean landmark distance (m), plus `dense_weight` x the mean distance of the votes of
    each landmark's `nearest` points from it (weighted by a Gaussian of `sigma_m` on the
    point-landmark distance, normalised per landmark): the points near a landmark learn to
    point at it directly, not only through the weighted mean; plus `weight_loss` x the
    cross-entropy of the vote weights against that Gaussian over all points (m-scaled by
    0.01): the network learns where to look, not only what to say.
    points (M, N, 3), target (M, L, 3); `mask` (M, L) bool keeps only the landmarks that have
    a target (None = all): every term is a mean over the kept landmarks."""
    error = (votes.landmarks - target).norm(dim=-1)  # (M, L)
    keep = torch.ones_like(error) if mask is None else mask.to(error.dtype)
    if not bool(keep.any()):
        raise ValueError("landmark_loss: the mask keeps no landmark")
    count = keep.sum()
    loss = (error * keep).sum() / count
    stats = {"landmark_mm": float(loss.detach()) * 1000.0}
    if dense_weight > 0:
        with torch.no_grad():
            distance2 = (
                points.square().sum(-1)[:, :, None]
                + target.square().sum(-1)[:, None]
                - 2 * points @ target.transpose(1, 2)
            ).clamp_min(0)  # (M, N, L)
            k = min(nearest, points.shape[1])
            near_all = torch.softmax(-distance2 / (2 * sigma_m**2), dim=1) if weight_loss > 0 else None
            near_d2, near_ids = distance2.topk(k, dim=1, largest=False)  # (M, k, L)
            near = torch.softmax(-near_d2 / (2 * sigma_m**2), dim=1)
        m, _, l = near_ids.shape
        rows = torch.arange(m)[:, None, None]
        cols = torch.arange(l)[None, None, :]
        near_offsets = votes.offsets[rows, near_ids, cols]  # (M, k, L, 3)
        near_points = points[rows, near_ids]  # (M, k, L, 3)
        vote_error = (near_points + near_offsets - target[:, None]).norm(dim=-1)
        dense = ((near * vote_error).sum(1) * keep).sum() / count
        loss = loss + dense_weight * dense
        stats["vote_mm"] = float(dense.detach()) * 1000.0
        if weight_loss > 0:
            cross_entropy = (-(near_all * votes.log_weights).sum(1) * keep).sum() / count
            loss = loss + weight_loss * 0.01 * cross_entropy
            stats["weight_ce"] = float(cross_entropy.detach())
    return loss, stats
