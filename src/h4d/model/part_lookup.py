"""The body part at any position of canonical (template) space: a voxel grid holding, per
cell, the part of the template vertex nearest its centre.

The part-based encoder (`encoder.part_assignment: canonical`) assigns each input point the
part where its predicted canonical position lands, instead of a separate 24-way classifier:
the position is learned much faster than the classes (docs/notes/results-h4d-cpu-v1.md "A part-based encoder"),
and the two then agree by construction. A lookup costs one gather per point.
"""

from __future__ import annotations

import torch
from torch import nn

from h4d.geometry.knn import nearest


class TemplatePartGrid(nn.Module):
    def __init__(self, template: torch.Tensor, part_ids: torch.Tensor, cell: float = 0.02, padding: float = 0.3):
        """template (V, 3) canonical body, part_ids (V,) its vertices' parts; the grid covers
        the template's box plus `padding` metres (positions beyond take the nearest cell)."""
        super().__init__()
        low = template.min(0).values - padding
        high = template.max(0).values + padding
        shape = torch.ceil((high - low) / cell).long() + 1  # (3,)
        axes = [low[d] + cell * torch.arange(int(shape[d])) for d in range(3)]
        centres = torch.stack(torch.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
        _, index = nearest(centres, template)
        grid = part_ids.long()[torch.from_numpy(index)].reshape(*shape.tolist())
        # derived from the body, so not stored in checkpoints
        self.register_buffer(
            "grid", grid.to(torch.uint8 if int(part_ids.max()) < 256 else torch.long), persistent=False
        )
        self.register_buffer("low", low.float(), persistent=False)
        self.register_buffer("upper", (shape - 1).float(), persistent=False)
        self.cell = float(cell)

    def forward(self, positions: torch.Tensor) -> torch.Tensor:
        """positions (..., 3) in template space -> part ids (...) long."""
        cells = ((positions.detach().float() - self.low) / self.cell).round()
        cells = torch.minimum(cells.clamp_min(0.0), self.upper).long()
        return self.grid[cells[..., 0], cells[..., 1], cells[..., 2]].long()
