"""Render dressed identities in a few poses to PNGs (docs/identities/); the command is
`python scripts/render_identities.py --out docs/identities`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

# Hand-set poses (axis-angle per SMPL joint) that exercise the clothing joints.
GALLERY_POSES: dict[str, dict[int, tuple[float, float, float]]] = {
    "T-pose": {},
    "arms down": {16: (0.0, 0.0, -1.2), 17: (0.0, 0.0, 1.2)},
    "stride": {
        1: (-0.6, 0.0, 0.1),
        2: (0.35, 0.0, -0.1),
        4: (1.0, 0.0, 0.0),
        5: (0.2, 0.0, 0.0),
        16: (0.0, 0.0, -1.2),
        17: (0.0, 0.0, 1.2),
        18: (0.0, -1.2, 0.0),
        19: (0.0, 0.3, 0.0),
    },
    "sit / reach": {
        1: (-1.4, 0.0, 0.1),
        2: (-1.4, 0.0, -0.1),
        4: (1.5, 0.0, 0.0),
        5: (1.5, 0.0, 0.0),
        3: (0.3, 0.0, 0.0),
        16: (0.0, 0.9, -0.3),
        17: (0.0, -0.2, 1.1),
        19: (0.0, 1.4, 0.0),
    },
}


def gallery_pose(name: str) -> torch.Tensor:
    pose = torch.zeros(1, 72)
    for joint, aa in GALLERY_POSES[name].items():
        pose[0, 3 * joint : 3 * joint + 3] = torch.tensor(aa)
    return pose


def render_grid(path: str | Path, panels, yaw_deg: float, size: float, suptitle: str) -> Path:
    """One row of (vertices, faces, vertex colours or None, title) meshes through the shared
    h4d.viz filmstrip renderer (vertex colours averaged per face)."""
    from h4d.viz.filmstrip import filmstrip
    from h4d.viz.render import SKIN

    row = []
    for vertices, faces, vertex_colors, _ in panels:
        colors = (
            np.broadcast_to(np.asarray(SKIN, np.float64), (len(faces), 3))
            if vertex_colors is None
            else np.asarray(vertex_colors)[faces].mean(axis=1)
        )
        row.append(("mesh", vertices, faces, colors))
    titles = [title for *_, title in panels]
    titles[0] = f"{suptitle}\n{titles[0]}"
    return filmstrip([row], path, col_titles=titles, panel_size=size, yaw_deg=yaw_deg)


def render_identities(
    identities, body, out_dir: str | Path, poses=tuple(GALLERY_POSES), yaw_deg: float = 20.0
) -> list[Path]:
    """One PNG per identity: naked and clothed in each pose (clothed vertices tinted)."""
    out_dir = Path(out_dir)
    faces = body.faces.numpy()
    paths = []
    for ident in identities:
        betas = torch.as_tensor(ident.betas)[None]
        covered = np.linalg.norm(ident.offsets, axis=1) > 0
        color = np.where(covered[:, None], [0.35, 0.55, 0.85], [0.92, 0.76, 0.66])
        panels = []
        for name in poses:
            pose = gallery_pose(name)
            with torch.no_grad():
                clothed = body(betas, pose, offsets=ident.offsets_for(pose)).vertices[0].numpy()
            panels.append((clothed, faces, color, f"{name}"))
        with torch.no_grad():
            naked = body(betas, gallery_pose("T-pose")).vertices[0].numpy()
        panels.insert(0, (naked, faces, None, "naked"))
        path = out_dir / f"{ident.id}.png"
        title = f"{ident.id}: " + " + ".join(ident.outfit)
        render_grid(path, panels, yaw_deg=yaw_deg, size=2.6, suptitle=title)
        paths.append(path)
    return paths


def render_pose_term(
    identity, body, path: str | Path, poses=("stride", "sit / reach"), yaw_deg: float = 20.0, scale: float = 0.01
) -> Path:
    """Posed clothed meshes coloured by the pose term's size |offsets_t - offsets| (0 to `scale` m)."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import colormaps

    betas = torch.as_tensor(identity.betas)[None]
    faces = body.faces.numpy()
    panels = []
    for name in poses:
        pose = gallery_pose(name)
        offsets_t = identity.offsets_for(pose)
        delta = (offsets_t[0] - torch.as_tensor(identity.offsets)).norm(dim=-1).numpy()
        color = colormaps["turbo"](np.clip(delta / scale, 0, 1))[:, :3]
        with torch.no_grad():
            verts = body(betas, pose, offsets=offsets_t).vertices[0].numpy()
        panels.append((verts, faces, color, f"{name}: pose term, max {delta.max() * 100:.1f} cm"))
    render_grid(path, panels, yaw_deg=yaw_deg, size=3.2, suptitle=f"{identity.id}: pose term, 0-{scale * 100:g} cm")
    return Path(path)
