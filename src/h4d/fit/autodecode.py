"""Auto-decoding: the codes (c_s, c_p, c_m, c_a) optimised against observed points with the
decoder frozen (the paper's "backward fitting"; REFERENCE.md "Backward fitting").

    result = fit_codes(model, observations, FitConfig())            # the reference protocol
    result = fit_codes(model, observations, FitConfig.fast(), init=model.encode(points))

Every iteration samples `surface_points` on the predicted clothed mesh of the observed
frames and scores them with a squared Chamfer distance (both directions; only observed ->
surface for partial input), plus mean(c_s²) and the Gaussian pose prior on every frame's
body joints. The reference weights change with the iteration it: data × (1 + it), shape
prior / (1 + it), pose prior 0.1 / (1 + it); Adam 3e-2, ×0.8 every 100 steps, 500 steps,
codes from N(0, 0.01). Frames outside `observations.observed` contribute nothing but are
decoded all the same: that is temporal completion and future prediction.

Shape-Comp's graph decoder costs most of an iteration (~1.5 s fwd+bwd for 30 frames on one
core), so `clothed_frames` decodes the clothing of that many random observed frames per
iteration only (an unbiased estimate of the all-frame data term).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

import torch
from tqdm import tqdm

from h4d.errors import InputError
from h4d.fit.observations import Observations
from h4d.fit.prior import GaussianPosePrior
from h4d.geometry.chamfer import chamfer_loss
from h4d.geometry.knn import KDTrees
from h4d.geometry.sampling import sample_surface
from h4d.model.h4d import H4D, Codes


@dataclass
class FitConfig:
    iterations: int = 500
    lr: float = 3e-2
    lr_decay: float = 0.8  # multiply the learning rate by this ...
    lr_decay_every: int = 100  # ... every this many iterations
    init_std: float = 0.01  # random initialisation N(0, init_std²) when no init codes are given
    stage: int = 2  # 1: fit the LMM body (no Motion-/Shape-Comp): cheap, clothing ignored
    coarse_iterations: int = 0  # stage-1 iterations (the LMM body, no clothing) before `iterations` of `stage`
    surface_points: int = 8192  # sampled on each predicted mesh every iteration
    observed_points: int | None = None  # at most this many observed points per frame (None: all)
    clothed_frames: int = 0  # frames whose clothing is decoded per iteration (0: every observed frame)
    data_weight: float = 1.0
    shape_prior_weight: float = 1.0
    pose_prior_weight: float = 0.1
    schedule: bool = True  # the reference's iteration-dependent weights (data up, priors down)
    fit_translation: bool = False  # also optimise a per-frame translation offset (user data: unknown centring)
    patience: int = (
        0  # stop when the data term has not improved by `min_improvement` (relative) for this many iterations
    )
    # the body's landmarks held to the encoder's estimate (Observations.landmarks; per frame,
    # each set about its own mean, weighted by the votes' precision): the points refine what
    # the landmarks leave open without pulling the joints off them. 0 = off (the reference).
    landmark_weight: float = 0.0
    min_improvement: float = 1e-3
    seed: int = 0

    def __post_init__(self) -> None:
        if (
            self.iterations < 0
            or self.coarse_iterations < 0
            or self.surface_points < 1
            or self.clothed_frames < 0
            or self.lr_decay_every < 1
            or not self.landmark_weight >= 0
        ):
            raise InputError(f"invalid fit configuration: {self}")
        if self.stage not in (1, 2):
            raise InputError(f"fit stage must be 1 or 2, got {self.stage}")

    @classmethod
    def fast(cls, **changes) -> "FitConfig":
        """The fast variant (BENCHMARKS.md "fitting"): from the encoder's codes (pass them as
        `init=`), 30 coarse iterations on the LMM body, then 10 of the full decoder on 4 random
        frames per step (the clothing code), 1024 points, Adam 1.5e-2, constant weights, early
        stopping. Against 40 coarse iterations, 2048 points and 1e-2 it is 1.4-1.6x faster and
        no worse on 10-12 test windows (BENCHMARKS.md "The fast fit's settings").

        The priors are the reference's first-iteration weights x 0.001: at x 1 they dominate a
        Chamfer term of ~1e-4 m² and pull the encoder's start toward the mean body (PVE 168 vs
        67 mm on novel windows, 251 vs 156 in completion, 260 vs 208 in prediction; docs/notes/results-h4d-cpu-v1.md,
        scripts/compare_fit_priors.py); at 0 nothing keeps unobserved frames plausible.

        The body is held to the encoder's landmarks (`landmark_weight` 10, when the model has
        a landmark path): without them the Chamfer terms pulled the shipped model's bodies off
        its feed-forward answer (12 `test` windows, 45-keypoint MPJPE 86.0 against 74.5 mm
        feed-forward; with them 75.2; docs/notes/results-h4d-0.5.0.md "Refining the feed-forward answer")."""
        values = dict(
            coarse_iterations=30,
            iterations=10,
            lr=1.5e-2,
            surface_points=1024,
            observed_points=1024,
            clothed_frames=4,
            schedule=False,
            patience=10,
            shape_prior_weight=1e-3 * cls.shape_prior_weight,
            pose_prior_weight=1e-3 * cls.pose_prior_weight,
            landmark_weight=10.0,
        )
        values.update(changes)
        return cls(**values)


@dataclass
class FitResult:
    codes: Codes
    history: list[dict] = field(default_factory=list)  # per iteration: total, data, shape_prior, pose_prior
    translation: torch.Tensor | None = None  # (T, 3) fitted offset added to every decoded frame (fit_translation)
    seconds: float = 0.0
    iterations: int = 0
    config: dict = field(default_factory=dict)


def random_codes(model: H4D, batch: int, std: float, generator: torch.Generator) -> Codes:
    """N(0, std²) codes of the model's sizes (the reference's initialisation)."""
    cfg = model.config
    sizes = (cfg.shape_dim, cfg.pose_dim, model.motion_dim, cfg.aux_dim)
    return Codes(*(torch.randn(batch, n, generator=generator) * std for n in sizes))


def fit_codes(
    model: H4D,
    observations: Observations,
    config: FitConfig = FitConfig(),
    init: Codes | None = None,
    prior: GaussianPosePrior | None = None,
    progress: bool = True,
) -> FitResult:
    """Optimise one window's codes against `observations` (model.config.num_frames frames).

    `init` starts from given codes (e.g. the encoder's); `config.coarse_iterations` first runs
    that many stage-1 iterations (the LMM body against the points: cheap, no clothing)."""
    frames = model.config.num_frames
    if observations.num_frames != frames:
        raise InputError(
            f"a fit takes {frames} frames, got {observations.num_frames} (longer sequences: "
            "h4d.apps.sequences splits them into overlapping windows)"
        )
    if config.stage == 2 and model.shape_comp is None and model.motion_comp is None:
        config = FitConfig(**{**asdict(config), "stage": 1})
    prior = prior or GaussianPosePrior.packaged()
    generator = torch.Generator().manual_seed(config.seed)
    start = time.perf_counter()
    for p in model.parameters():
        p.requires_grad_(False)
    codes = (init.detach() if init is not None else random_codes(model, 1, config.init_std, generator)).to(
        torch.float32
    )
    codes = Codes(*(t.clone().requires_grad_(True) for t in codes.tensors()))
    translation = torch.zeros(frames, 3, requires_grad=config.fit_translation)
    variables = codes.tensors() + ([translation] if config.fit_translation else [])
    obs = observations.subsampled(config.observed_points, config.seed)
    ids = landmark_ids(model, obs) if config.landmark_weight > 0 and obs.landmarks is not None else None
    trees = KDTrees([obs.frames[t] for t in obs.observed_frames])
    tree_of = {t: i for i, t in enumerate(obs.observed_frames)}
    history: list[dict] = []
    passes = [(1, config.coarse_iterations)] if config.coarse_iterations > 0 else []
    passes.append((config.stage, config.iterations))
    total = sum(n for _, n in passes)
    bar = tqdm(total=total, desc="fit", unit="it", disable=not progress, leave=False)
    it_global = 0
    for stage, iterations in passes:
        optimizer = torch.optim.Adam(variables, lr=config.lr)
        scheduler = torch.optim.lr_scheduler.StepLR(optimizer, config.lr_decay_every, config.lr_decay)
        best, stale = float("inf"), 0
        for it in range(iterations):
            optimizer.zero_grad(set_to_none=True)
            terms = _objective(model, codes, translation, obs, trees, tree_of, stage, config, prior, generator, it, ids)
            terms["total"].backward()
            optimizer.step()
            scheduler.step()
            row = {k: float(v.detach()) for k, v in terms.items()}
            row["stage"] = stage
            history.append(row)
            it_global += 1
            bar.update(1)
            bar.set_postfix(data=f"{row['data']:.2e}")
            if config.patience:
                if row["data"] < best * (1 - config.min_improvement):
                    best, stale = row["data"], 0
                else:
                    stale += 1
                    if stale >= config.patience:
                        break
    bar.close()
    return FitResult(
        codes.detach(),
        history,
        translation.detach() if config.fit_translation else None,
        time.perf_counter() - start,
        it_global,
        asdict(config),
    )


def _objective(
    model: H4D,
    codes: Codes,
    translation: torch.Tensor,
    obs: Observations,
    trees: KDTrees,
    tree_of: dict[int, int],
    stage: int,
    config: FitConfig,
    prior: GaussianPosePrior,
    generator: torch.Generator,
    it: int,
    landmark_ids: torch.Tensor | None = None,
) -> dict[str, torch.Tensor]:
    observed = obs.observed_frames
    chosen = observed
    if stage == 2 and config.clothed_frames and config.clothed_frames < len(observed):
        pick = torch.randperm(len(observed), generator=generator)[: config.clothed_frames]
        chosen = sorted(observed[int(i)] for i in pick)
    anchored = landmark_ids is not None
    vertices, poses, body = _decode_frames(model, codes, stage, chosen, with_body=anchored)
    vertices = vertices + translation[chosen][:, None]
    samples = sample_surface(vertices, model.body.faces, config.surface_points, generator)
    data = chamfer_loss(
        samples, trees, [tree_of[t] for t in chosen], predicted_to_observed=not obs.partial, observed_to_predicted=True
    ).mean()
    shape_prior = codes.c_s.square().mean()
    pose_prior = prior.penalty(poses).mean()
    scale = float(1 + it) if config.schedule else 1.0
    total = (
        config.data_weight * scale * data
        + config.shape_prior_weight / scale * shape_prior
        + config.pose_prior_weight / scale * pose_prior
    )
    terms = {"data": data.detach(), "shape_prior": shape_prior.detach(), "pose_prior": pose_prior.detach()}
    if anchored:
        joints, naked = body
        term = landmark_term(landmark_ids, joints, naked, obs)
        total = total + config.landmark_weight * term
        terms["landmarks"] = term.detach()
    return {"total": total, **terms}


def landmark_ids(model: H4D, obs: Observations) -> torch.Tensor:
    """The surface landmarks' vertex ids that `obs.landmarks` (after the 24 joints) estimate."""
    from h4d.data.landmarks import NUM_JOINTS, surface_landmark_ids

    ids = getattr(model, "landmark_vertex_ids", None)
    ids = surface_landmark_ids(model.body) if ids is None else ids
    if obs.landmarks is not None and obs.landmarks.shape[1] != NUM_JOINTS + len(ids):
        raise InputError(
            f"{obs.landmarks.shape[1]} landmarks per frame; this body has {NUM_JOINTS} joints + {len(ids)} surface ones"
        )
    return torch.as_tensor(ids, dtype=torch.long)


def landmark_term(ids: torch.Tensor, joints: torch.Tensor, naked: torch.Tensor, obs: Observations) -> torch.Tensor:
    """Mean weighted squared distance (m²) of the decoded body's landmarks (the 24 joints, then
    the vertices `ids`) from the observed frames' estimated ones, each frame's set about its
    own mean (so the term ignores where the frame sits: the points decide that).
    joints (T, 24, 3), naked (T, V, 3)."""
    from h4d.data.landmarks import landmarks

    frames = torch.as_tensor(obs.observed_frames, dtype=torch.long)
    decoded = landmarks(joints[frames], naked[frames], ids)  # (F, L, 3)
    target = torch.as_tensor(obs.landmarks, dtype=decoded.dtype)[frames]
    weights = torch.as_tensor(obs.landmark_weights, dtype=decoded.dtype)[frames]
    weights = weights / weights.mean(-1, keepdim=True).clamp_min(1e-12)  # each frame counts the same
    error = (decoded - decoded.mean(-2, keepdim=True)) - (target - target.mean(-2, keepdim=True))
    return (weights * error.square().sum(-1)).mean()


def decode_frames(model: H4D, codes: Codes, stage: int, frames: list[int]) -> tuple[torch.Tensor, torch.Tensor]:
    """The predicted surface of `frames` (F, V, 3) (clothed in stage 2 when the model has
    Shape-Comp, else the naked body) and every frame's final poses (T, 72)."""
    vertices, poses, _ = _decode_frames(model, codes, stage, frames)
    return vertices, poses


def _decode_frames(model: H4D, codes: Codes, stage: int, frames: list[int], with_body: bool = False):
    """decode_frames, and with `with_body` every frame's joints (T, 24, 3) and naked body (T, V, 3)."""
    index = torch.as_tensor(frames, dtype=torch.long)
    if stage == 1 or model.shape_comp is None:
        decoded = model.decode(codes, stage=stage, with_clothed=False)
        vertices = decoded.vertices_naked[0, index]
    else:
        decoded = model.decode(codes, stage=2, with_clothed=False, offset_frames=index)
        clothed = model.body.forward_sequence(codes.c_s, decoded.poses[:, index], decoded.offsets, with_naked=False)
        vertices = clothed.vertices_clothed[0]
    body = (decoded.joints[0], decoded.vertices_naked[0]) if with_body else None
    return vertices, decoded.poses[0], body
