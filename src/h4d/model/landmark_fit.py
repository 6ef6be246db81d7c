"""The body from its landmarks: shape, pose (twist included) and translation of a window.

    fit = fit_landmarks(body, marks, surface_ids, weights=None)   # marks (T, L, 3)
    fit.betas (10,), fit.poses (T, 72), fit.transl (T, 3), fit.error_mm (T,)

Two steps. (1) Closed form, per frame: each part's global rotation is the Kabsch
rotation that takes its landmarks in the T-pose (its own joint, its children's joints,
its front and side markers and its vertex keypoints, relative to its joint) onto the
observed ones; SMPL's local rotations are G_parent^T G_j. (2) A few Adam steps on all
frames together, on the weighted landmark distances through the body model itself, with
one shape for the window and a small pull of β towards the mean: this corrects the
closed form where skinning blends parts (shoulders, hips) and fits the shape the bones'
lengths imply. The result fixes every joint's full rotation, twist included, which
joints alone cannot.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from h4d.body.joints import NUM_JOINTS, SMPL_PARENTS
from h4d.body.rotations import matrix_to_axis_angle
from h4d.data.correspondences import pose_part_ids
from h4d.errors import InputError


@dataclass
class LandmarkFit:
    betas: torch.Tensor  # (S,)
    poses: torch.Tensor  # (T, 72) axis-angle, SMPL's convention
    transl: torch.Tensor  # (T, 3) added to the body's landmarks
    error_mm: torch.Tensor  # (T,) mean landmark distance after the fit


def part_members(body, surface_ids: torch.Tensor) -> list[list[int]]:
    """For every joint j, the landmark indices that move rigidly with its part: joint j, its
    children's joints, and the surface landmarks whose vertex lies on part j."""
    parts = pose_part_ids(body.segmentation, body.parents, body.keypoint_joint_ids)[surface_ids.cpu()]
    members = []
    for joint in range(NUM_JOINTS):
        ids = [joint] + [k for k, p in enumerate(SMPL_PARENTS) if p == joint]
        ids += [NUM_JOINTS + i for i in torch.nonzero(parts == joint).flatten().tolist()]
        members.append(ids)
    return members


def _kabsch(source: torch.Tensor, target: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """Rotations R (..., 3, 3) minimising sum_k w_k |R s_k - t_k|^2 over vectors (..., K, 3)."""
    cross = (source * weights[..., None]).transpose(-1, -2) @ target  # (..., 3, 3)
    u, _, vh = torch.linalg.svd(cross.double())
    v = vh.transpose(-1, -2)
    fix = torch.ones(*cross.shape[:-2], 3, dtype=torch.float64, device=cross.device)
    fix[..., 2] = torch.sign(torch.linalg.det(v @ u.transpose(-1, -2)))
    return (v @ torch.diag_embed(fix) @ u.transpose(-1, -2)).to(source.dtype)


def closed_form_poses(
    rest: torch.Tensor, observed: torch.Tensor, members: list[list[int]], weights: torch.Tensor | None = None
) -> torch.Tensor:
    """rest (L, 3) landmarks of the shaped T-pose body, observed (T, L, 3) -> local
    rotations (T, 24, 3, 3). Each part is fitted about its own joint (its landmarks
    relative to the joint, the joint itself weighted out)."""
    frames = observed.shape[0]
    w = observed.new_ones(frames, observed.shape[1]) if weights is None else weights
    global_rot = []
    for joint, ids in enumerate(members):
        ids_t = torch.as_tensor(ids[1:], device=observed.device)
        source = (rest[ids_t] - rest[joint])[None].expand(frames, -1, -1)
        target = observed[:, ids_t] - observed[:, joint : joint + 1]
        global_rot.append(_kabsch(source, target, w[:, ids_t]))
    glob = torch.stack(global_rot, dim=1)  # (T, 24, 3, 3)
    eye = torch.eye(3, dtype=glob.dtype, device=glob.device).expand(frames, 3, 3)
    parent = torch.stack([eye if p < 0 else glob[:, p] for p in SMPL_PARENTS], dim=1)
    return parent.transpose(-1, -2) @ glob


def body_landmarks(body, betas: torch.Tensor, poses: torch.Tensor, surface_ids: torch.Tensor) -> torch.Tensor:
    """betas (B, S), poses (B, T, 72) -> landmarks (B, T, 24 + S', 3), translation-free."""
    out = body.forward_sequence(betas, poses, vertex_ids=surface_ids)
    return torch.cat([out.joints[:, :, :NUM_JOINTS], out.vertices], dim=2)


def solve_shape(
    body, poses: torch.Tensor, marks: torch.Tensor, surface_ids: torch.Tensor, weights: torch.Tensor, shape_prior: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """With the rotations fixed, the landmarks are linear in (β, translation): a joint is its
    parent plus a rotated rest bone, a vertex a weighted sum of rotated rest offsets. Solve
    that least-squares problem exactly. poses (T, 72), marks and weights (T, L, ...) ->
    betas (1, S), transl (T, 3)."""
    frames, count = marks.shape[:2]
    basis = torch.cat([marks.new_zeros(1, body.num_betas), torch.eye(body.num_betas, dtype=marks.dtype)])
    batch = basis.shape[0]
    posed = body_landmarks(body, basis, poses[None].expand(batch, -1, -1), surface_ids)  # (S+1, T, L, 3)
    base = posed[0]
    columns = (posed[1:] - base).permute(1, 2, 3, 0).reshape(frames, count * 3, -1)  # (T, 3L, S)
    # unknowns [β (S), t_0 .. t_T-1 (3T)]: translation t_f enters frame f's rows as the identity
    s = body.num_betas
    rows = frames * count * 3
    design = marks.new_zeros(rows, s + 3 * frames)
    design[:, :s] = columns.reshape(rows, s)
    eye = torch.eye(3, dtype=marks.dtype).repeat(count, 1)  # (3L, 3)
    for f in range(frames):
        design[f * count * 3 : (f + 1) * count * 3, s + 3 * f : s + 3 * f + 3] = eye
    sqrt_w = weights.sqrt().repeat_interleave(3, dim=1).reshape(rows, 1)
    rhs = (marks - base).reshape(rows, 1)
    a, b = design * sqrt_w, rhs * sqrt_w
    normal = a.T @ a
    normal[:s, :s] += shape_prior * frames * count * torch.eye(s, dtype=marks.dtype)  # mean loss -> sums
    solution = torch.linalg.solve(normal.double(), (a.T @ b).double()).to(marks.dtype)[:, 0]
    return solution[:s][None], solution[s:].reshape(frames, 3)


def gauss_newton(
    body,
    betas: torch.Tensor,
    poses: torch.Tensor,
    transl: torch.Tensor,
    marks: torch.Tensor,
    surface_ids: torch.Tensor,
    weights: torch.Tensor,
    iterations: int = 8,
    damping: float = 1e-4,
    shape_prior: float = 1e-4,
    step: float = 1e-3,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Levenberg-Marquardt on the window's shape and every frame's pose and translation
    together (shape and spine rotations trade off: fitting them in turn converges slowly).
    The Jacobian comes from central differences, all probes in one batched body evaluation;
    the normal equations keep their structure: a shared shape block and one 75 x 75 block
    per frame, eliminated by the Schur complement. betas (1, S), poses (T, 72), transl
    (T, 3), marks (T, L, 3), weights (T, L) -> betas, poses, transl."""
    frames, count = marks.shape[:2]
    s = body.num_betas
    params = torch.cat([poses, transl], dim=1)  # (T, 75)
    n = params.shape[1]
    sqrt_w = weights.sqrt().repeat_interleave(3, dim=1)  # (T, 3L)
    target = marks.reshape(frames, count * 3)
    eye_n = step * torch.eye(n, dtype=params.dtype)
    eye_s = step * torch.eye(s, dtype=params.dtype)
    prior = shape_prior * count  # per frame: the loss is a mean over landmarks, the normal equations a sum

    def evaluate(shape: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """shape (K, S), p (K, T, 75) -> landmarks (K, T, 3L)."""
        marks_p = body_landmarks(body, shape, p[..., :72], surface_ids)  # (K, T, L, 3)
        return (marks_p + p[..., None, 72:]).reshape(shape.shape[0], frames, count * 3)

    def cost(shape: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """Per frame: weighted squared distance + the frame's share of the shape prior."""
        r = (evaluate(shape, p[None])[0] - target) * sqrt_w
        return r.square().sum(-1) + prior * shape.square().sum()

    current = cost(betas, params)
    lam = torch.full((frames,), damping, dtype=torch.float64)  # per frame: each frame's step is its own
    for _ in range(iterations):
        # pose probes: frame f's parameter k moved, all frames at once (each frame depends only on its own)
        pose_probes = torch.cat([params[None] + eye_n[:, None], params[None] - eye_n[:, None]])  # (2n, T, 75)
        shape_probes = torch.cat([betas + eye_s, betas - eye_s, betas])  # (2S + 1, S)
        values_pose = evaluate(betas.expand(2 * n, -1), pose_probes)  # (2n, T, 3L)
        values_shape = evaluate(shape_probes, params[None].expand(2 * s + 1, -1, -1))  # (2S+1, T, 3L)
        residual = (values_shape[-1] - target) * sqrt_w  # (T, 3L)
        j_pose = ((values_pose[:n] - values_pose[n:]) / (2 * step)).permute(1, 2, 0) * sqrt_w[..., None]  # (T, 3L, n)
        j_shape = ((values_shape[:s] - values_shape[s : 2 * s]) / (2 * step)).permute(1, 2, 0) * sqrt_w[
            ..., None
        ]  # (T, 3L, S)
        jj = lambda a, b: (a.transpose(1, 2) @ b).double()  # noqa: E731
        a_pp, a_ps, a_ss = jj(j_pose, j_pose), jj(j_pose, j_shape), jj(j_shape, j_shape).sum(0)
        g_p, g_s = jj(j_pose, residual[..., None]), jj(j_shape, residual[..., None]).sum(0)
        a_pp = a_pp + lam[:, None, None] * torch.diag_embed(a_pp.diagonal(dim1=1, dim2=2) + 1e-6)
        a_ss = (
            a_ss
            + float(lam.mean()) * torch.diag(a_ss.diagonal() + 1e-6)
            + prior * frames * torch.eye(s, dtype=torch.float64)
        )
        g_s = g_s + prior * frames * betas.double().reshape(s, 1)
        # Schur complement: eliminate every frame's block, solve for the shape, back-substitute
        inv_app_aps = torch.linalg.solve(a_pp, torch.cat([a_ps, g_p], dim=2))  # (T, n, S + 1)
        reduced = a_ss - (a_ps.transpose(1, 2) @ inv_app_aps[..., :s]).sum(0)
        reduced_g = g_s - (a_ps.transpose(1, 2) @ inv_app_aps[..., s:]).sum(0)
        d_shape = torch.linalg.solve(reduced, -reduced_g)  # (S, 1)
        d_pose = -inv_app_aps[..., s:] - inv_app_aps[..., :s] @ d_shape  # (T, n, 1)
        new_betas = betas + d_shape.T.to(betas.dtype)
        new_params = params + d_pose[..., 0].to(params.dtype)
        new_cost = cost(new_betas, new_params)
        # Levenberg-Marquardt's safeguard: keep a frame's step only where its cost fell (else
        # damp it harder: towards gradient descent); the shared shape moves when the total fell
        better = new_cost <= current
        if bool(new_cost.sum() <= current.sum()):
            betas = new_betas
        params = torch.where(better[:, None], new_params, params)
        lam = torch.where(better, lam * 0.3, lam * 10.0).clamp(1e-7, 1e7)
        current = cost(betas, params)
    return betas, params[:, :72], params[:, 72:]


def fit_landmarks(
    body,
    marks: torch.Tensor,
    surface_ids: torch.Tensor,
    weights: torch.Tensor | None = None,
    iterations: int = 0,
    lr: float = 0.005,
    shape_prior: float = 1e-5,
    betas_init: torch.Tensor | None = None,
    rounds: int = 2,
    lm_steps: int = 8,
) -> LandmarkFit:
    """marks (T, L, 3) observed landmarks of one window (translation removed or not),
    weights (T, L) non-negative (e.g. 1 / spread^2, normalised), None = equal.
    `rounds` alternations of the closed-form rotations and the exact shape solve, starting
    at β = betas_init (default the mean); then `lm_steps` Levenberg-Marquardt steps on
    shape, poses and translations together; then `iterations` Adam steps on everything
    (0 = none: Levenberg-Marquardt converges on exact landmarks).
    `shape_prior` is the weight of |β|^2 against the mean squared landmark distance (m^2)."""
    if marks.ndim != 3 or marks.shape[-1] != 3 or marks.shape[1] != NUM_JOINTS + len(surface_ids):
        raise InputError(f"landmarks must be (T, {NUM_JOINTS + len(surface_ids)}, 3), got {tuple(marks.shape)}")
    if not torch.isfinite(marks).all():
        raise InputError("landmarks contain NaN or infinite values")
    if weights is not None and (
        weights.shape != marks.shape[:2] or not torch.isfinite(weights).all() or (weights < 0).any()
    ):
        raise InputError(f"landmark weights must be finite, non-negative and {tuple(marks.shape[:2])}")
    marks = marks.float()
    frames = marks.shape[0]
    w = marks.new_ones(marks.shape[:2]) if weights is None else weights.float()
    w = w / w.mean(dim=1, keepdim=True).clamp_min(1e-12)
    betas = (marks.new_zeros(1, body.num_betas) if betas_init is None else betas_init.float().reshape(1, -1)).clone()
    members = part_members(body, surface_ids)
    with torch.no_grad():
        for round_ in range(rounds):  # rotations at this shape, then the shape at these rotations
            rest = body_landmarks(body, betas, marks.new_zeros(1, 1, 72), surface_ids)[0, 0]
            local = closed_form_poses(rest, marks, members, w)
            poses = matrix_to_axis_angle(local).reshape(frames, 72)
            transl = marks[:, 0] - rest[0]  # the pelvis joint does not move with its own rotation
            if round_ < rounds - 1 or rounds == 1:
                betas, transl = solve_shape(body, poses, marks, surface_ids, w, shape_prior)
    with torch.no_grad():
        if lm_steps > 0:
            betas, poses, transl = gauss_newton(
                body, betas, poses, transl, marks, surface_ids, w, iterations=lm_steps, shape_prior=shape_prior
            )
    if iterations > 0:
        poses = poses.clone().requires_grad_(True)
        transl = transl.clone().requires_grad_(True)
        betas = betas.requires_grad_(True)
        optimiser = torch.optim.Adam([poses, transl, betas], lr=lr)
        for _ in range(iterations):
            predicted = body_landmarks(body, betas, poses[None], surface_ids)[0] + transl[:, None]
            loss = (w * (predicted - marks).square().sum(-1)).mean() + shape_prior * betas.square().sum()
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            optimiser.step()
    with torch.no_grad():
        predicted = body_landmarks(body, betas, poses[None], surface_ids)[0] + transl[:, None]
        error = (predicted - marks).norm(dim=-1).mean(-1) * 1000.0
    return LandmarkFit(betas.detach()[0], poses.detach(), transl.detach(), error)


def fit_motion_codes(
    body,
    lmm,
    betas: torch.Tensor,
    transl: torch.Tensor,
    marks: torch.Tensor,
    surface_ids: torch.Tensor,
    weights: torch.Tensor,
    c_p: torch.Tensor,
    c_m: torch.Tensor,
    steps: int = 60,
    lr: float = 0.02,
    code_prior: float = 1e-5,
) -> tuple[torch.Tensor, torch.Tensor]:
    """The LMM codes whose body follows the landmarks: Adam on (c_p, c_m) through the LMM's
    decode, from their projection of the per-frame fit. Projecting per-frame poses onto the
    LMM spreads each frame's error (a flipped twist, a jittery root) over the window; fitting
    the codes to the landmarks keeps the LMM body where the evidence is.
    betas (S,), transl (T, 3), marks (T, L, 3), weights (T, L), c_p (72,), c_m (K,) -> c_p, c_m.
    `code_prior` pulls c_m (unit variance when the LMM is whitened) towards the mean motion."""
    w = weights / weights.mean(dim=1, keepdim=True).clamp_min(1e-12)
    c_p = c_p.detach().clone()[None].requires_grad_(True)
    c_m = c_m.detach().clone()[None].requires_grad_(True)
    optimiser = torch.optim.Adam([c_p, c_m], lr=lr)
    with torch.enable_grad():
        for _ in range(steps):
            predicted = body_landmarks(body, betas[None], lmm.decode(c_p, c_m), surface_ids)[0] + transl[:, None]
            loss = (w * (predicted - marks).square().sum(-1)).mean() + code_prior * c_m.square().sum()
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            optimiser.step()
    return c_p.detach()[0], c_m.detach()[0]
