"""GroupNorm for vertex-major features (V, B, C), the layout of the graph decoder.

nn.GroupNorm wants (B, C, V); transposing a (6890, 30, C) tensor costs as much as the
normalisation itself. Here the statistics come from reductions over the leading (vertex)
axis, which are fast in this layout, and the backward pass is written out by hand: autograd
through the forward's sums and products materialises several full-size temporaries
(expanded gradients times x, twice per norm) and was the graph decoder's largest cost in
auto-decoding (BENCHMARKS.md "A hand-written GroupNorm backward"). The hand-written one
reads the gradient and x twice and writes dx once.
"""

from __future__ import annotations

import torch
from torch import nn
from torch.autograd.function import once_differentiable


def group_norm_vertex_major(features: torch.Tensor, norm: nn.GroupNorm) -> torch.Tensor:
    """nn.GroupNorm's result for features laid out (V, B, C): statistics per batch item and
    group, over vertices and the group's channels; the same gradients for x, weight, bias."""
    if features.ndim != 3 or features.shape[-1] != norm.num_channels:
        raise ValueError(f"expected (V, B, {norm.num_channels}) features, got {tuple(features.shape)}")
    return group_norm_with_constant(features, features.new_zeros(features.shape[1], 0), norm)[0]


def group_norm_with_constant(
    features: torch.Tensor, constant: torch.Tensor, norm: nn.GroupNorm
) -> tuple[torch.Tensor, torch.Tensor]:
    """GroupNorm of the concatenation [features (V, B, C), constant (B, E) repeated on every
    vertex] over C + E channels, returned as its two parts (V, B, C) and (B, E), without
    building the (V, B, C + E) concatenation: the graph decoder's blocks append the pose
    embedding (the same for every vertex) to their input, and the constant part's statistics,
    normalisation and gradients cost (B, E) work instead of (V, B, E)."""
    if (
        features.ndim != 3
        or constant.ndim != 2
        or constant.shape[0] != features.shape[1]
        or features.shape[-1] + constant.shape[-1] != norm.num_channels
    ):
        raise ValueError(
            f"expected (V, B, C) features and (B, E) constant channels with C + E = {norm.num_channels}, "
            f"got {tuple(features.shape)} and {tuple(constant.shape)}"
        )
    weight = norm.weight if norm.affine else None
    bias = norm.bias if norm.affine else None
    return _VertexMajorGroupNorm.apply(features, constant.to(features.dtype), weight, bias, norm.num_groups, norm.eps)


def _per_channel(per_group: torch.Tensor, channels: int) -> torch.Tensor:
    """(B, G) -> (B, C), each group's value repeated over its channels."""
    batch, groups = per_group.shape
    return per_group[..., None].expand(batch, groups, channels // groups).reshape(batch, channels)


def _group_sum(per_channel: torch.Tensor, groups: int) -> torch.Tensor:
    """(B, C) -> (B, G), summed over each group's channels."""
    return per_channel.reshape(per_channel.shape[0], groups, -1).sum(-1)


class _VertexMajorGroupNorm(torch.autograd.Function):
    """x (V, B, C) and c (B, E), c's channels standing for V identical copies each."""

    @staticmethod
    def forward(
        ctx,
        x: torch.Tensor,
        c: torch.Tensor,
        weight: torch.Tensor | None,
        bias: torch.Tensor | None,
        groups: int,
        eps: float,
    ):
        num_vertices, batch, own = x.shape
        channels = own + c.shape[1]
        count = num_vertices * (channels // groups)
        # Group statistics in float64: E[x²] − E[x]² loses digits in float32 when |mean| >> std.
        c64 = c.double()
        sum_c = torch.cat([x.sum(dim=0).double(), num_vertices * c64], dim=1)  # (B, C + E)
        sum_sq_c = torch.cat([x.square().sum(dim=0).double(), num_vertices * c64.square()], dim=1)
        mean_g = _group_sum(sum_c, groups) / count  # (B, G)
        var_g = (_group_sum(sum_sq_c, groups) / count - mean_g**2).clamp_min(0.0)
        mean = _per_channel(mean_g, channels)  # (B, C + E), float64
        rstd = _per_channel(torch.rsqrt(var_g + eps), channels)
        scale = rstd * weight.double() if weight is not None else rstd
        shift = (bias.double() if bias is not None else 0.0) - mean * scale
        ctx.save_for_backward(x, c, mean, rstd, weight)
        ctx.groups = groups
        out_x = torch.addcmul(shift[:, :own].to(x.dtype), x, scale[:, :own].to(x.dtype))  # one pass over x
        out_c = (c64 * scale[:, own:] + shift[:, own:]).to(x.dtype)
        return out_x, out_c

    @staticmethod
    @once_differentiable
    def backward(ctx, grad_x_out: torch.Tensor, grad_c_out: torch.Tensor):
        x, c, mean, rstd, weight = ctx.saved_tensors
        groups = ctx.groups
        num_vertices, batch, own = x.shape
        channels = own + c.shape[1]
        count = num_vertices * (channels // groups)
        grad = grad_x_out.contiguous()
        grad_c = grad_c_out.double()  # Σ_v of the V copies' gradients
        sum_g = torch.cat([grad.sum(dim=0).double(), grad_c], dim=1)  # (B, C + E): Σ_v dy
        sum_gx = torch.cat([(grad * x).sum(dim=0).double(), grad_c * c.double()], dim=1)  # Σ_v dy·x
        sum_gxhat = rstd * (sum_gx - mean * sum_g)  # Σ_v dy·x̂ per channel
        w = weight.double() if weight is not None else torch.ones(channels, dtype=torch.float64, device=x.device)
        dx = dc = None
        if ctx.needs_input_grad[0] or ctx.needs_input_grad[1]:
            # dx = rstd·(w·dy − mean_group(w·dy) − x̂·mean_group(w·dy·x̂)), as a·dy + b·x + k per (B, C)
            g1 = _per_channel(_group_sum(w * sum_g, groups), channels) / count
            g2 = _per_channel(_group_sum(w * sum_gxhat, groups), channels) / count
            a = rstd * w
            b = -rstd * rstd * g2
            k = -rstd * g1 - mean * b
            if ctx.needs_input_grad[0]:
                dx = torch.addcmul(k[:, :own].to(x.dtype), grad, a[:, :own].to(x.dtype))
                dx.addcmul_(x, b[:, :own].to(x.dtype))
            if ctx.needs_input_grad[1]:  # the V copies' gradients summed
                dc = (a[:, own:] * grad_c + num_vertices * (b[:, own:] * c.double() + k[:, own:])).to(c.dtype)
        grad_weight = sum_gxhat.sum(0).to(x.dtype) if weight is not None and ctx.needs_input_grad[2] else None
        grad_bias = sum_g.sum(0).to(x.dtype) if ctx.needs_input_grad[3] else None
        return dx, dc, grad_weight, grad_bias, None, None
