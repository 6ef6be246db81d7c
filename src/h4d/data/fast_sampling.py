"""Training-time surface sampling for the data loader: the same exact method as
`h4d.geometry.sampling` (one alias-table proposal per window, per-frame rejection), fused
into one NVIDIA Warp CPU kernel when `warp-lang` is installed, else the torch reference.

Torch runs the method as ~40 memory-bound array passes over 250k candidates; the kernel
does one pass and writes each point once (about 3x faster for 30 x 8192 points). It is
for constant meshes only (no autograd) and is not used for the stored evaluation points,
which come from the torch reference so they do not depend on what is installed.
"""

from __future__ import annotations

import functools

import torch

from h4d.geometry.sampling import MIN_ACCEPTANCE, SurfaceSamples, _check, alias_table, sample_surface_full


@functools.lru_cache(maxsize=1)
def _warp():
    """The warp module and the compiled kernel, or None without warp-lang."""
    try:
        import warp as wp
    except ImportError:
        return None
    wp.config.log_level = wp.LOG_ERROR  # no banner in every data-loader process
    wp.init()
    wp.set_module_options({"enable_backward": False})  # forward only: compiles faster

    @wp.kernel
    def sample_frames(
        keep: wp.array(dtype=wp.float32),  # (F,) alias table of the proposal
        alias: wp.array(dtype=wp.int32),  # (F,)
        areas: wp.array2d(dtype=wp.float32),  # (F, B) face-major
        proposal: wp.array(dtype=wp.float32),  # (F,) max over frames
        faces: wp.array2d(dtype=wp.int32),  # (F, 3)
        planes: wp.array3d(dtype=wp.float32),  # (3, V, B) coordinate planes
        seed: int,
        n: int,
        points: wp.array3d(dtype=wp.float32),  # (B, n, 3) out
        face_ids: wp.array2d(dtype=wp.int32),  # (B, n) out: the face of each point
        bary: wp.array3d(dtype=wp.float32),  # (B, n, 3) out: its barycentric coordinates
    ):
        b = wp.tid()
        state = wp.rand_init(seed, b)
        num_faces = keep.shape[0]
        i = int(0)
        while i < n:  # each frame draws candidates until it has accepted n
            k = wp.randi(state, 0, num_faces)
            f = k
            if wp.randf(state) >= keep[k]:
                f = alias[k]
            if wp.randf(state) * proposal[f] < areas[f, b]:
                r = wp.sqrt(wp.randf(state))  # uniform on the triangle
                w2 = r * wp.randf(state)
                w1 = r - w2
                w0 = 1.0 - r
                c0 = faces[f, 0]
                c1 = faces[f, 1]
                c2 = faces[f, 2]
                for d in range(3):
                    points[b, i, d] = w0 * planes[d, c0, b] + w1 * planes[d, c1, b] + w2 * planes[d, c2, b]
                face_ids[b, i] = f
                bary[b, i, 0] = w0
                bary[b, i, 1] = w1
                bary[b, i, 2] = w2
                i += 1

    @wp.kernel
    def face_areas_and_max(
        faces: wp.array2d(dtype=wp.int32),  # (F, 3)
        planes: wp.array3d(dtype=wp.float32),  # (3, V, B) coordinate planes
        areas: wp.array2d(dtype=wp.float32),  # (F, B) out
        proposal: wp.array(dtype=wp.float32),  # (F,) out: max over frames
    ):
        f = wp.tid()
        biggest = float(0.0)
        c0 = faces[f, 0]
        c1 = faces[f, 1]
        c2 = faces[f, 2]
        for b in range(planes.shape[2]):
            p0 = wp.vec3(planes[0, c0, b], planes[1, c0, b], planes[2, c0, b])
            p1 = wp.vec3(planes[0, c1, b], planes[1, c1, b], planes[2, c1, b])
            p2 = wp.vec3(planes[0, c2, b], planes[1, c2, b], planes[2, c2, b])
            a = 0.5 * wp.length(wp.cross(p1 - p0, p2 - p0))
            areas[f, b] = a
            biggest = wp.max(biggest, a)
        proposal[f] = biggest

    return wp, sample_frames, face_areas_and_max


def warp_available() -> bool:
    return _warp() is not None


def sample_points(
    vertices: torch.Tensor, faces: torch.Tensor, n: int, generator: torch.Generator | None = None, backend: str = "auto"
) -> torch.Tensor:
    """Area-weighted iid points, vertices (B, V, 3) constant meshes -> (B, n, 3) float32.
    backend: "auto" (warp when installed and the input is a float32 CPU tensor without
    grad, else torch), "warp" or "torch"."""
    return sample_points_full(vertices, faces, n, generator, backend).points


def sample_points_full(
    vertices: torch.Tensor, faces: torch.Tensor, n: int, generator: torch.Generator | None = None, backend: str = "auto"
) -> SurfaceSamples:
    """`sample_points` with each point's face (B, n) and barycentric coordinates (B, n, 3)."""
    if backend not in ("auto", "warp", "torch"):
        raise ValueError(f"unknown backend {backend!r}")
    usable = vertices.device.type == "cpu" and vertices.dtype == torch.float32 and not vertices.requires_grad
    if backend == "torch" or (backend == "auto" and not (usable and warp_available())):
        return sample_surface_full(vertices, faces, n, generator)
    if not usable or not warp_available():
        raise RuntimeError("the warp sampler needs warp-lang and a float32 CPU tensor without grad")
    faces = faces.to(dtype=torch.long)
    _check(vertices, faces, n)
    wp, sample_frames, face_areas_and_max = _warp()
    B, F = vertices.shape[0], faces.shape[0]
    with torch.no_grad():
        # torch tensors stay bound to names while warp reads their memory
        faces_i32 = faces.int().contiguous()
        # (3, V, B) planes: free when the meshes come from h4d.data.compose (a view of them)
        planes_t = vertices.permute(2, 1, 0).contiguous()
        faces32, planes = wp.from_torch(faces_i32), wp.from_torch(planes_t)
        areas = torch.empty(F, B, dtype=torch.float32)  # face-major
        proposal = torch.empty(F, dtype=torch.float32)
        wp.launch(
            face_areas_and_max,
            dim=F,
            device="cpu",
            inputs=[faces32, planes, wp.from_torch(areas), wp.from_torch(proposal)],
        )
        rate = (areas.sum(0, dtype=torch.float64) / proposal.sum(dtype=torch.float64)).min().item()
        if not rate >= MIN_ACCEPTANCE:  # unrelated meshes, or a zero-area frame (the reference raises)
            return sample_surface_full(vertices, faces, n, generator)
        keep, alias = alias_table(proposal)
        keep32, alias32 = keep.float(), alias.int()
        seed = int(torch.randint(0, 2**31 - 1, (1,), generator=generator))
        points = torch.empty(B, n, 3, dtype=torch.float32)
        face_ids = torch.empty(B, n, dtype=torch.int32)
        bary = torch.empty(B, n, 3, dtype=torch.float32)
        wp.launch(
            sample_frames,
            dim=B,
            device="cpu",
            inputs=[
                wp.from_torch(keep32),
                wp.from_torch(alias32),
                wp.from_torch(areas),
                wp.from_torch(proposal),
                faces32,
                planes,
                seed,
                n,
                wp.from_torch(points),
                wp.from_torch(face_ids),
                wp.from_torch(bary),
            ],
        )
    return SurfaceSamples(points=points, face_ids=face_ids.long(), barycentrics=bary)
