"""`h4d body export --format smplx`: the open body loads in smplx and gives the vertices
BodyModel gives, for random shapes and poses."""

from __future__ import annotations

import pytest
import torch

from h4d.cli.main import main

smplx = pytest.importorskip("smplx")


def test_smplx_loads_the_exported_body(tmp_path):
    from h4d.body.model import BodyModel

    assert main(["body", "export", "open-smpl", "--format", "smplx", "-o", str(tmp_path)]) == 0
    model = smplx.create(str(tmp_path), model_type="smpl", gender="neutral", num_betas=10)
    body = BodyModel.load("open-smpl")
    g = torch.Generator().manual_seed(0)
    betas = torch.randn(4, 10, generator=g)
    pose = torch.randn(4, 72, generator=g) * 0.4
    transl = torch.randn(4, 3, generator=g)
    with torch.no_grad():
        theirs = model(betas=betas, global_orient=pose[:, :3], body_pose=pose[:, 3:], transl=transl)
        ours = body(betas, pose, transl=transl)
    assert theirs.vertices.shape == ours.vertices.shape
    assert (theirs.vertices - ours.vertices).abs().max().item() < 1e-5
    assert (theirs.joints[:, :24] - ours.joints).abs().max().item() < 1e-5
