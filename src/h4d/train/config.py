"""The run configuration of `h4d train` / `h4d lmm fit`: body, network, data, LMM, optimiser.

Defaults are the paper's (REFERENCE.md "Training"); shipped variants live in
`h4d/configs/*.yaml` (`paper`, `cpu`, `tiny`) and load with `load_run_config`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from h4d.config import load_config
from h4d.errors import InputError
from h4d.paths import packaged
from h4d.model.config import H4DConfig

CONFIG_DIR = packaged("configs")


@dataclass
class StageConfig:
    batch_size: int = 16
    lr: float = 1e-4
    lr_decayed: float = 1e-5  # Adam lr from `lr_decay_step` on
    lr_decay_step: int = 200_000
    steps_per_batch: int = 5  # optimizer steps per loaded batch (the reference code's inner loop)
    # Frames whose clothing offsets are decoded and supervised per step (stage 2); 0 = all.
    # Shape-Comp's GRU still runs over all frames: only the graph decoder is subsampled.
    offset_frames: int = 0
    # Vertices whose body L1 is supervised per step, a fresh random subset each step (the
    # mean over a uniform subset is an unbiased estimate of the full-mesh term); 0 = all.
    # Only those are skinned: skinning is ~40 % of a stage-1 step on the full mesh.
    supervised_vertices: int = 0
    # Frames drawn from each training window, 0 = all. Only stage 0 (the per-point head sees
    # frames, not windows: 30 nearly equal frames cost 30 times as much as one) may set it;
    # stages 1 and 2 encode whole windows.
    frames_per_window: int = 0
    # Default stopping budget when the CLI gives neither --steps nor --minutes; None = none
    # (the paper trains until stopped). Not compared when a run is resumed.
    max_steps: int | None = None  # total optimizer steps of the stage
    max_minutes: float | None = None  # wall-clock minutes of one invocation
    # Stage 2: the trained encoder's learning rate as a fraction of `lr` (the shape, pose and
    # motion encoders; the auxiliary encoder and the decoders get `lr`), so stage 2 fine-tunes
    # what stage 1 learnt while the new networks learn at full speed. 1 = the paper's.
    encoder_lr_scale: float = 1.0
    # Linear learning-rate warm-up over the stage's first steps: a fresh Adam's first updates
    # are ~lr on every weight (m / sqrt(v) = ±1), which knocks a trained network off its
    # optimum (stage 2, warm starts); 0 = none, the paper's.
    warmup_steps: int = 0

    def __post_init__(self) -> None:
        for name in ("batch_size", "steps_per_batch", "lr_decay_step"):
            if getattr(self, name) < 1:
                raise InputError(f"{name} must be >= 1, got {getattr(self, name)}")
        if (
            self.offset_frames < 0
            or self.supervised_vertices < 0
            or (self.max_steps or 0) < 0
            or (self.max_minutes or 0) < 0
        ):
            raise InputError("offset_frames, max_steps and max_minutes must be >= 0")
        if not (self.lr > 0 and self.lr_decayed > 0):
            raise InputError("learning rates must be positive")
        if self.warmup_steps < 0:
            raise InputError(f"warmup_steps must be >= 0, got {self.warmup_steps}")
        if not self.encoder_lr_scale > 0:
            raise InputError(f"encoder_lr_scale must be > 0, got {self.encoder_lr_scale}")

    def lr_at(self, step: int) -> float:
        lr = self.lr if step < self.lr_decay_step else self.lr_decayed
        return lr * min(1.0, (step + 1) / self.warmup_steps) if self.warmup_steps else lr


@dataclass
class TrainConfig:
    # Stage 0 (beyond the paper, encoder.part_head only): the per-frame PointNet and the
    # per-point head alone, on their per-point terms, before stage 1 (h4d.train.objective).
    stage0: StageConfig = field(
        default_factory=lambda: StageConfig(
            batch_size=32, lr=1e-3, lr_decayed=3e-4, lr_decay_step=3000, steps_per_batch=1, frames_per_window=4
        )
    )
    stage1: StageConfig = field(default_factory=lambda: StageConfig(batch_size=16))
    stage2: StageConfig = field(default_factory=lambda: StageConfig(batch_size=4))
    val_every: int = 5000  # optimizer steps between validations (and best.pt updates)
    val_windows: int = 100  # first windows of the dataset's fixed validation split; 0 = all
    val_batch: int = 4
    checkpoint_every: int = 1000  # last.pt is also written at every validation and at the end
    log_every: int = 50  # TensorBoard / progress-bar loss averaging window
    num_workers: int = 0  # DataLoader worker processes per training process
    threads: int = 0  # torch intra-op threads per process; 0 = torch's default
    grad_clip: float = 0.0  # max gradient norm; 0 = off (the reference code does not clip)
    # Turn every training window by a random angle about the vertical axis (h4d.train.augment).
    # Needs lmm.root_relative (world axis-angle LMM deltas change under a turn) when the LMM is used.
    augment_yaw: bool = False
    seed: int = 0  # network initialisation and the per-step offset-frame draws
    device: str = "auto"  # "auto" (cuda when available), "cpu", "cuda"

    def __post_init__(self) -> None:
        for name in ("val_every", "checkpoint_every", "log_every", "val_batch"):
            if getattr(self, name) < 1:
                raise InputError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.val_windows < 0 or self.num_workers < 0 or self.threads < 0 or self.grad_clip < 0:
            raise InputError("val_windows, num_workers, threads and grad_clip must be >= 0")
        if self.device not in ("auto", "cpu", "cuda"):
            raise InputError(f"device must be auto, cpu or cuda, got {self.device!r}")
        for name in ("stage1", "stage2"):
            if getattr(self, name).frames_per_window:
                raise InputError(f"train.{name}.frames_per_window must be 0: stages 1 and 2 encode whole windows")

    def stage(self, stage: int) -> StageConfig:
        if stage == 0:
            return self.stage0
        if stage == 1:
            return self.stage1
        if stage == 2:
            return self.stage2
        raise InputError(f"training stage must be 0, 1 or 2, got {stage}")


@dataclass
class DataConfig:
    n_points: int = 8192  # input points per frame
    seed: int = 0  # identity / point draws of the training windows (Open4DDataset)

    def __post_init__(self) -> None:
        if self.n_points < 1:
            raise InputError(f"n_points must be >= 1, got {self.n_points}")


@dataclass
class LMMConfig:
    variance_rot: float = 0.9  # explained-variance threshold of the orientation PCA
    variance_body: float = 0.9  # ... and of the body-joint PCA
    whiten: bool = False  # unit-variance coefficients (h4d.model.lmm); the paper's LMM is not whitened
    root_relative: bool = False  # orientation deltas log(R_0^T R_t) instead of world axis-angle differences

    def __post_init__(self) -> None:
        for name in ("variance_rot", "variance_body"):
            if not 0.0 < getattr(self, name) <= 1.0:
                raise InputError(f"lmm.{name} must be in (0, 1], got {getattr(self, name)}")


@dataclass
class RunConfig:
    body: str = "open-smpl"  # shipped body name or an SMPL-format file
    model: H4DConfig = field(default_factory=H4DConfig)
    data: DataConfig = field(default_factory=DataConfig)
    lmm: LMMConfig = field(default_factory=LMMConfig)
    train: TrainConfig = field(default_factory=TrainConfig)


def load_run_config(name_or_path: str | Path = "paper", overrides: list[str] | tuple[str, ...] = ()) -> RunConfig:
    """A shipped config name (`paper`, `cpu`, `tiny`) or a YAML path, then `key=value` overrides."""
    return load_config(RunConfig, name_or_path, CONFIG_DIR, list(overrides))
