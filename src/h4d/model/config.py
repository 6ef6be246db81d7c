"""Network widths, ablation switches and loss weights of H4D. Defaults = REFERENCE.md."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, is_dataclass
from typing import Any

from h4d.errors import InputError


@dataclass
class EncoderConfig:
    spatial_hidden: int = 128  # h of the ResNet-PointNet (fc_pos 3 -> 2h, blocks 2h -> h)
    spatial_blocks: int = 5
    frame_hidden: int = 128  # h of the shallow per-frame PointNet
    frame_layers: int = 3
    frame_feature: int = 128  # per-frame feature fed to the temporal GRUs
    gru_hidden: int = 512
    gru_layers: int = 2


@dataclass
class MotionCompConfig:
    gru_hidden: int = 512
    gru_layers: int = 2


@dataclass
class ShapeCompConfig:
    gru_hidden: int = 512
    gru_layers: int = 2
    latent_dim: int = 128  # per-frame clothing latent fed to the graph decoder
    pose_embed_hidden: int = 63
    pose_embed_dim: int = 32
    coarse_channels: int = 64  # channels of the fc output on the coarsest level
    block_widths: tuple[int, ...] = (512, 512, 256, 256, 128, 128, 64, 64)
    cheb_orders: tuple[int, int, int] = (1, 2, 1)  # Chebyshev terms of the three convs per block
    output_order: int = 2  # Chebyshev terms of the final conv to 3 channels
    num_levels: int = 4  # mesh levels V, V/2, V/4, V/8
    norm_groups: int = 32


@dataclass
class LossWeights:
    """Weights of the paper's Eq. (4) per training stage (supplementary Sec. 1.3)."""

    shape: float = 1.0  # lambda_s: ||c_s - beta*||^2
    lmm_vertices: float = 1.0  # lambda_r1 (stage 1): L1 of the LMM body
    motion_vertices: float = 0.0  # lambda_r2 (stage 2): L1 of the Motion-Comp body
    offsets: float = 0.0  # lambda_r3 (stage 2): L1 of the canonical offsets

    @classmethod
    def stage(cls, stage: int) -> "LossWeights":
        if stage == 1:
            return cls(shape=1.0, lmm_vertices=1.0, motion_vertices=0.0, offsets=0.0)
        if stage == 2:
            return cls(shape=1.0, lmm_vertices=0.0, motion_vertices=1.0, offsets=30.0)
        raise InputError(f"training stage must be 1 or 2, got {stage}")


@dataclass
class H4DConfig:
    num_frames: int = 30
    shape_dim: int = 10
    pose_dim: int = 72
    aux_dim: int = 128
    motion_dim_without_lmm: int = 90  # c_m size when the LMM is ablated away
    encoder: EncoderConfig = field(default_factory=EncoderConfig)
    motion_comp: MotionCompConfig = field(default_factory=MotionCompConfig)
    shape_comp: ShapeCompConfig = field(default_factory=ShapeCompConfig)
    stage1_loss: LossWeights = field(default_factory=lambda: LossWeights.stage(1))
    stage2_loss: LossWeights = field(default_factory=lambda: LossWeights.stage(2))
    # Ablations (paper Fig. 6a; PROTOCOL.md baselines).
    use_lmm: bool = True  # False = "-LMM": every frame starts from c_p, Motion-Comp does the rest
    use_motion_comp: bool = True  # False = "-Motion c_a": final poses are the LMM poses
    temporal_encoder: str = "gru"  # "pointnet" = "-GRU Enc.": OFlow-style PointNet over (x,y,z)*T
    use_shape_comp: bool = True  # False = "-Shape c_a": no clothing offsets
    shape_comp_gru: bool = True  # False = per-frame CAPE-style decoder (noise-robustness baseline)

    def __post_init__(self) -> None:
        if self.temporal_encoder not in ("gru", "pointnet"):
            raise InputError(f"temporal_encoder must be 'gru' or 'pointnet', got {self.temporal_encoder!r}")
        if len(self.shape_comp.block_widths) < self.shape_comp.num_levels:
            raise InputError("the offset decoder needs at least one block per mesh level")
        if self.num_frames < 2:
            raise InputError(f"num_frames must be >= 2, got {self.num_frames}")

    @classmethod
    def narrow(cls, **overrides: Any) -> "H4DConfig":
        """A CPU-sized variant: same structure, about a quarter of the widths."""
        config = cls(
            encoder=EncoderConfig(spatial_hidden=32, frame_hidden=32, frame_feature=64, gru_hidden=128),
            motion_comp=MotionCompConfig(gru_hidden=128),
            shape_comp=ShapeCompConfig(
                gru_hidden=128, latent_dim=64, coarse_channels=32,
                block_widths=(128, 128, 64, 64, 32, 32, 32, 32), norm_groups=8,
            ),
        )
        for key, value in overrides.items():
            setattr(config, key, value)
        config.__post_init__()
        return config

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "H4DConfig":
        return _from_dict(cls, data)


def _from_dict(kind: type, data: dict):
    if not isinstance(data, dict):
        raise InputError(f"{kind.__name__}: expected a mapping, got {type(data).__name__}")
    known = {f.name: f for f in fields(kind)}
    unknown = set(data) - set(known)
    if unknown:
        raise InputError(f"{kind.__name__}: unknown keys {sorted(unknown)}")
    values = {}
    for name, value in data.items():
        default = known[name].default_factory() if callable(known[name].default_factory) else known[name].default
        if is_dataclass(default):
            values[name] = _from_dict(type(default), value)
        elif isinstance(default, tuple):
            values[name] = tuple(value)
        else:
            values[name] = value
    return kind(**values)
