"""h4d: an open implementation of H4D (CVPR 2022), the compact compositional 4D
representation of moving, clothed humans, on an open SMPL-format body model.

The Python API (docs/api.md): `h4d.load_model`, `h4d.reconstruct`, `h4d.autodecode`, `h4d.complete`,
`h4d.predict`, `h4d.retarget`, `h4d.load_motion`, `h4d.load_frames`, `h4d.BodyModel`; they are
imported on first use, so `import h4d` stays fast (no torch until a function needs it).
"""

__version__ = "0.7.0"

_API = {
    "load_model": "h4d.api",
    "reconstruct": "h4d.api",
    "autodecode": "h4d.api",
    "complete": "h4d.api",
    "predict": "h4d.api",
    "retarget": "h4d.api",
    "load_motion": "h4d.api",
    "load_frames": "h4d.api",
    "Model": "h4d.api",
    "Reconstruction": "h4d.apps.reconstruct",
    "Codes": "h4d.model.h4d",
    "Decoded": "h4d.model.h4d",
    "BodyModel": "h4d.body.model",
    "InputError": "h4d.errors",
}
__all__ = ["__version__", *_API]


def __getattr__(name: str):
    if name in _API:
        import importlib

        return getattr(importlib.import_module(_API[name]), name)
    raise AttributeError(f"module 'h4d' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
