"""The template part grid (h4d.model.part_lookup) and the encoder's canonical part assignment."""

import torch

from h4d.model.part_lookup import TemplatePartGrid


def test_a_position_takes_the_part_of_the_nearest_template_vertex():
    g = torch.Generator().manual_seed(0)
    # 24 parts, each a cluster of 30 vertices within 5 cm of its centre; centres 30 cm apart
    centres = torch.stack(torch.meshgrid(*(torch.arange(n) * 0.3 for n in (4, 3, 2)), indexing="ij"), -1).reshape(24, 3)
    template = (centres[:, None] + 0.1 * (torch.rand(24, 30, 3, generator=g) - 0.5)).reshape(-1, 3)
    parts = torch.arange(24).repeat_interleave(30)
    grid = TemplatePartGrid(template, parts, cell=0.01)
    assert (grid(template) == parts).float().mean() > 0.98  # exact but for cell rounding
    near = centres[:, None] + 0.1 * (torch.rand(24, 50, 3, generator=g) - 0.5)
    assert torch.equal(grid(near), torch.arange(24)[:, None].expand(-1, 50))
    # beyond the padded box a position takes the nearest cell's part
    assert int(grid(torch.tensor([[50.0, -50.0, 0.0]]))) == 3 * 6  # the cluster at (0.9, 0, 0)


def test_the_encoder_fits_the_parts_its_canonical_positions_land_in(toy_body):
    from h4d.body.joints import SMPL_PARENTS
    from h4d.model.config import EncoderConfig, H4DConfig
    from h4d.model.encoders import CompositionalEncoder
    from h4d.model.part_rotations import part_rotations

    encoder_config = EncoderConfig(
        spatial_hidden=16,
        frame_hidden=16,
        frame_feature=32,
        gru_hidden=32,
        frame_pose_head=True,
        part_head=True,
        part_assignment="canonical",
    )
    torch.manual_seed(0)
    encoder = CompositionalEncoder(
        H4DConfig.narrow(encoder=encoder_config), 7, SMPL_PARENTS, (toy_body.v_template, toy_body.segmentation)
    ).eval()
    points = torch.randn(1, 30, 100, 3) * 0.4
    out = encoder(points)
    canonical = out.point_estimates.canonical.reshape(30, 100, 3)
    labels = encoder.temporal.part_grid(canonical)
    fitted = part_rotations(
        points.reshape(30, 100, 3), canonical, torch.nn.functional.one_hot(labels, 24).float(), SMPL_PARENTS
    )
    torch.testing.assert_close(out.frame_rotations[0], fitted, atol=1e-5, rtol=0)
