import dataclasses

import pytest
import torch
from torch import nn

from h4d.config import to_dict
from h4d.model.checkpoint import model_state, restore_matching
from h4d.model.config import EncoderConfig, H4DConfig
from h4d.model.encoders import CompositionalEncoder
from h4d.model.widen import widen_tensor


class Holder(nn.Module):
    """Just the encoder, under the name H4D gives it (restore_matching reads model.encoder)."""

    def __init__(self, config: H4DConfig):
        super().__init__()
        self.encoder = CompositionalEncoder(config, motion_dim=11)


def config_with(**encoder) -> H4DConfig:
    base = EncoderConfig(
        spatial_hidden=8,
        spatial_blocks=2,
        frame_hidden=8,
        frame_layers=3,
        frame_feature=16,
        gru_hidden=16,
        pose_head="rot6d",
        frame_pose_head=True,
    )
    return H4DConfig.narrow(encoder=dataclasses.replace(base, **encoder))


def payload_of(holder: Holder, config: H4DConfig) -> dict:
    return {"model": model_state(holder), "config": {"model": to_dict(config)}, "path": "stored.pt"}


def trained_like(holder: Holder) -> Holder:
    """Non-trivial weights: biases off zero, so a wrong column offset changes the output."""
    with torch.no_grad():
        for p in holder.parameters():
            p.add_(0.3 * torch.randn_like(p))
    return holder


def test_widen_tensor_keeps_a_concatenated_layer_exact():
    torch.manual_seed(0)
    narrow_a, narrow_b = nn.Linear(3, 4), nn.Linear(8, 2)  # b reads cat([a(x), pooled a(x)])
    wide_a, wide_b = nn.Linear(3, 7), nn.Linear(14, 2)
    wide_a.weight.data = widen_tensor(narrow_a.weight.data, wide_a.weight.data)
    wide_a.bias.data = widen_tensor(narrow_a.bias.data, wide_a.bias.data)
    wide_b.weight.data = widen_tensor(narrow_b.weight.data, wide_b.weight.data, [(4, 7), (4, 7)])
    wide_b.bias.data = widen_tensor(narrow_b.bias.data, wide_b.bias.data)
    x = torch.randn(5, 3)

    def run(a, b):
        h = torch.relu(a(x))
        return b(torch.cat([h, h.max(0, keepdim=True).values.expand_as(h)], -1))

    torch.testing.assert_close(run(wide_a, wide_b), run(narrow_a, narrow_b))
    # a wrong layout (one segment) reads new units where old ones were: the output changes
    wrong = nn.Linear(14, 2)
    wrong.weight.data = widen_tensor(narrow_b.weight.data, wrong.weight.data)
    wrong.bias.data = wide_b.bias.data
    assert (run(wide_a, wrong) - run(narrow_a, narrow_b)).abs().max() > 1e-3


def test_widen_tensor_refuses_shrinking_and_bad_layouts():
    with pytest.raises(ValueError, match="cannot widen"):
        widen_tensor(torch.zeros(4, 4), torch.zeros(3, 4))
    with pytest.raises(ValueError, match="do not cover"):
        widen_tensor(torch.zeros(4, 4), torch.zeros(4, 6), [(3, 6)])


def grown_from_stored(seed: int, **grown):
    """A trained-like stored encoder and one grown from it by restore_matching, checked to
    compute the same codes: (stored, grown, points, the stored codes)."""
    torch.manual_seed(seed)
    stored_config = config_with()
    stored = trained_like(Holder(stored_config)).eval()
    bigger = Holder(config_with(**grown)).eval()
    restored, kept = restore_matching(payload_of(stored, stored_config), bigger)
    assert kept == [] and restored == len(model_state(bigger))
    points = torch.randn(2, stored_config.num_frames, 50, 3) * 0.4
    with torch.no_grad():
        before, after = stored.encoder(points), bigger.encoder(points)
    for name in ("c_s", "c_p", "c_m", "c_a", "frame_rotations"):
        torch.testing.assert_close(getattr(after, name), getattr(before, name), atol=1e-5, rtol=1e-5)
    out = bigger.encoder(points)
    (out.c_m.square().sum() + out.frame_rotations.square().sum()).backward()
    return stored, bigger, points, before


@pytest.mark.parametrize(
    "wider",
    [
        dict(frame_hidden=12),
        dict(frame_pool_width=40),
        dict(frame_feature=24),
        dict(frame_hidden=12, frame_pool_width=40, frame_feature=24),
    ],
)
def test_a_widened_encoder_computes_the_stored_function_and_then_learns(wider):
    stored, widened, _, _ = grown_from_stored(1, **wider)
    # the new units are live: the weights that read them get a gradient at once
    temporal, narrow = widened.encoder.temporal, stored.encoder.temporal
    readers = [
        (temporal.frame_pointnet.fc_c.weight, narrow.frame_pointnet.fc_c.weight),
        (temporal.frame_pose.weight, narrow.frame_pose.weight),
    ]
    grown = [(w, n) for w, n in readers if w.shape[1] > n.shape[1]]
    assert grown
    for weight, narrow_weight in grown:
        assert weight.grad[:, narrow_weight.shape[1] :].abs().sum() > 0


@pytest.mark.parametrize("grown", [dict(frame_layers=5), dict(frame_layers=4, frame_hidden=12, frame_pool_width=40)])
def test_a_deepened_encoder_computes_the_stored_function_and_then_learns(grown):
    _, deeper, points, before = grown_from_stored(2, **grown)
    # the stored last layer moved to the end; the inserted ones are live (they get gradients)
    layers = deeper.encoder.temporal.frame_pointnet.layers
    assert len(layers) == grown["frame_layers"]
    assert layers[2].weight.grad.abs().sum() > 0
    # a stored layer dropped instead of the identity inserted would change the function
    wrong = Holder(config_with(**grown)).eval()
    wrong.load_state_dict(deeper.state_dict())
    with torch.no_grad():
        wrong.encoder.temporal.frame_pointnet.layers[2].bias.add_(0.5)
        changed = wrong.encoder(points).c_m
    assert (changed - before.c_m).abs().max() > 1e-3


def test_deepening_refuses_what_it_cannot_keep_exact():
    from h4d.model.widen import deepen_layers

    with pytest.raises(ValueError, match="can only deepen"):
        deepen_layers({}, "layers.", 1, 3, 8)
    with pytest.raises(ValueError, match="can only deepen"):
        deepen_layers({}, "layers.", 3, 3, 8)
    stored = {
        f"layers.{i}.{k}": torch.zeros(8, 16) if k == "weight" else torch.zeros(8)
        for i in range(2)
        for k in ("weight", "bias")
    }
    stored["layers.1.weight"] = torch.zeros(8, 10)  # does not read [features, pooled] of width 8
    with pytest.raises(ValueError, match="reads 10 features"):
        deepen_layers(stored, "layers.", 2, 3, 8)
