"""Depth images by ray casting (Embree through trimesh), pinhole cameras, back-projection.

    camera = Camera.look_at(position, target, fov_deg=60, width=512, height=512)
    depth = render_depth(vertices, faces, camera)        # (H, W) metres along the view axis, 0 = no hit
    points = back_project(depth, camera)                  # (N, 3) world points of the hit pixels

One ray per pixel centre; the depth is the z-distance along the camera's viewing axis
(what a depth sensor reports), not the ray length. 512 x 512 rays against a 14k-face body
take ~0.15 s on one core of this machine.

`orbit_cameras` is PROTOCOL.md's spatial-completion rig: 2.5 m from the body centre at chest
height, one full turn about the vertical (Y) axis over the frames.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from h4d.errors import InputError


@dataclass
class Camera:
    position: np.ndarray  # (3,) world
    rotation: np.ndarray  # (3, 3) camera-to-world; columns: right, up, backward (the camera looks along -z)
    fov_deg: float = 60.0  # vertical field of view
    width: int = 512
    height: int = 512

    def __post_init__(self) -> None:
        self.position = np.asarray(self.position, np.float64).reshape(3)
        self.rotation = np.asarray(self.rotation, np.float64).reshape(3, 3)
        if not (np.isfinite(self.position).all() and np.isfinite(self.rotation).all()):
            raise InputError("camera position and rotation must be finite")
        if not (0 < self.fov_deg < 180) or self.width < 1 or self.height < 1:
            raise InputError(
                f"camera needs 0 < fov < 180 degrees and a positive image size, got {self.fov_deg}, "
                f"{self.width} x {self.height}"
            )
        if not np.allclose(self.rotation.T @ self.rotation, np.eye(3), atol=1e-6):
            raise InputError("camera rotation is not orthonormal")

    @classmethod
    def look_at(cls, position, target, up=(0.0, 1.0, 0.0), **kwargs) -> "Camera":
        position, target, up = (np.asarray(v, np.float64) for v in (position, target, up))
        backward = position - target
        if np.linalg.norm(backward) < 1e-9:
            raise InputError("camera position and target coincide")
        backward /= np.linalg.norm(backward)
        right = np.cross(up, backward)
        if np.linalg.norm(right) < 1e-9:
            raise InputError("camera up vector is parallel to the viewing direction")
        right /= np.linalg.norm(right)
        return cls(position, np.stack([right, np.cross(backward, right), backward], 1), **kwargs)

    @property
    def focal(self) -> float:
        """Focal length in pixels."""
        return 0.5 * self.height / np.tan(np.radians(self.fov_deg) / 2)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["position"], d["rotation"] = self.position.tolist(), self.rotation.tolist()
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "Camera":
        try:
            if "rotation" in d:
                return cls(
                    d["position"],
                    d["rotation"],
                    float(d.get("fov_deg", 60.0)),
                    int(d.get("width", 512)),
                    int(d.get("height", 512)),
                )
            return cls.look_at(
                d["position"],
                d["target"],
                d.get("up", (0, 1, 0)),
                fov_deg=float(d.get("fov_deg", 60.0)),
                width=int(d.get("width", 512)),
                height=int(d.get("height", 512)),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"camera needs position and rotation (or target), fov_deg, width, height: {exc}") from None

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(N, 3) world points -> (N,) column u and row v in pixels (pixel centres at +0.5, as
        `pixel_rays`) and (N,) depth along the viewing axis (<= 0: behind the camera; u, v are
        then meaningless)."""
        local = (np.asarray(points, np.float64) - self.position) @ self.rotation  # right, up, backward
        depth = -local[:, 2]
        safe = np.where(depth > 1e-9, depth, 1.0)
        u = self.focal * local[:, 0] / safe + 0.5 * self.width
        v = -self.focal * local[:, 1] / safe + 0.5 * self.height
        return u, v, depth

    def in_image(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N,) whether each world point is in front of the camera and inside its image, and
        (N,) its depth along the viewing axis."""
        u, v, depth = self.project(points)
        inside = (depth > 1e-6) & (u >= 0) & (u < self.width) & (v >= 0) & (v < self.height)
        return inside, depth

    def pixel_rays(self) -> np.ndarray:
        """(H*W, 3) world directions through the pixel centres, row-major from the top-left
        pixel, with unit component along the viewing axis (so hit distance = depth)."""
        j, i = np.meshgrid(np.arange(self.width) + 0.5, np.arange(self.height) + 0.5)
        x = (j - 0.5 * self.width) / self.focal
        y = -(i - 0.5 * self.height) / self.focal
        local = np.stack([x, y, -np.ones_like(x)], -1).reshape(-1, 3)
        return local @ self.rotation.T


def render_depth(vertices: np.ndarray, faces: np.ndarray, camera: Camera) -> np.ndarray:
    """(H, W) depth in metres of the nearest surface along each pixel's ray; 0 where none."""
    return render_depth_faces(vertices, faces, camera)[0]


def render_depth_faces(vertices: np.ndarray, faces: np.ndarray, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """(H, W) depth in metres (0 where nothing is hit) and (H, W) index of the face hit (-1 = none):
    which surface each pixel sees, e.g. the person or the room of one combined mesh."""
    import trimesh
    from trimesh.ray.ray_pyembree import RayMeshIntersector

    mesh = trimesh.Trimesh(np.asarray(vertices, np.float64), np.asarray(faces), process=False)
    rays = camera.pixel_rays()
    lengths = np.linalg.norm(rays, axis=1)
    origins = np.broadcast_to(camera.position, rays.shape)
    hits, ray_ids, face_ids = RayMeshIntersector(mesh).intersects_location(
        origins, rays / lengths[:, None], multiple_hits=False
    )
    depth = np.zeros(len(rays))
    face = np.full(len(rays), -1, dtype=np.int64)
    distance = np.linalg.norm(hits - camera.position, axis=1)
    depth[ray_ids] = distance / lengths[ray_ids]  # ray length -> distance along the viewing axis
    face[ray_ids] = face_ids
    return depth.reshape(camera.height, camera.width), face.reshape(camera.height, camera.width)


def back_project(depth: np.ndarray, camera: Camera) -> np.ndarray:
    """(H, W) depth (0 / non-finite = no measurement) -> (N, 3) world points."""
    depth = np.asarray(depth, np.float64)
    if depth.shape != (camera.height, camera.width):
        raise InputError(f"depth image is {depth.shape}, the camera's is {(camera.height, camera.width)}")
    valid = np.isfinite(depth) & (depth > 0)
    rays = camera.pixel_rays()[valid.reshape(-1)]
    return camera.position + rays * depth.reshape(-1)[valid.reshape(-1), None]


def orbit_cameras(
    vertices: np.ndarray, distance: float = 2.5, fov_deg: float = 60.0, size: int = 512, chest: float = 0.7
) -> list[Camera]:
    """One camera per frame of (T, V, 3) meshes: `distance` m from the body centre (the
    middle of the frame's bounding box in X and Z) at chest height (`chest` of the way up
    its bounding box), looking horizontally at it, at azimuth 360° t / T."""
    cameras = []
    frames = len(vertices)
    for t, v in enumerate(np.asarray(vertices)):
        low, high = v.min(0), v.max(0)
        centre = np.array([(low[0] + high[0]) / 2, low[1] + chest * (high[1] - low[1]), (low[2] + high[2]) / 2])
        angle = 2 * np.pi * t / frames
        position = centre + distance * np.array([np.sin(angle), 0.0, np.cos(angle)])
        cameras.append(Camera.look_at(position, centre, fov_deg=fov_deg, width=size, height=size))
    return cameras
