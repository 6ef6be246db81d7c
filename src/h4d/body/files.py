"""Reading SMPL-format body files (`.npz`, or chumpy-free `.pkl`) into plain arrays.

The same code path serves the shipped open-smpl builds and a user's SMPL / SMPL-H file.
`.npz` files are read without unpickling (a crafted file cannot run code): a sparse matrix
(e.g. SMPL's J_regressor) is stored as its parts, `KEY.data`, `KEY.indices`, `KEY.indptr`,
`KEY.shape` and `KEY.format` ("csr" or "csc", scipy's own `save_npz` layout), or dense.
A `.pkl` (SMPL's own format) is read by a restricted unpickler (h4d.body.safe_pickle) that
resolves only numpy arrays, scipy sparse matrices and chumpy objects (read as their stored
arrays, chumpy itself never imported): a crafted file cannot run code, and is refused with
the class it asked for named.
"""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np

from h4d.errors import InputError
from h4d.io import load_npz
from h4d.paths import packaged

ASSETS = packaged("body", "assets")
SHIPPED = {"open-smpl": ASSETS / "open-smpl.npz", "open-smpl-lite": ASSETS / "open-smpl-lite.npz"}

REQUIRED_KEYS = ("v_template", "shapedirs", "posedirs", "J_regressor", "weights", "kintree_table", "f")

# SMPL's vertex keypoints (the smplx package's order: nose, eyes, ears, feet, finger tips);
# valid for every 6890-vertex SMPL-topology file (SMPL, SMPL-H).
SMPL_KEYPOINT_VERTEX_IDS = (
    331,
    6260,
    2800,
    4071,
    583,
    3216,
    3226,
    3387,
    6617,
    6624,
    6787,
    2746,
    2319,
    2445,
    2556,
    2673,
    6191,
    5782,
    5905,
    6016,
    6133,
)


def resolve_body_path(name_or_path: str | Path) -> tuple[Path, str]:
    key = str(name_or_path)
    if key in SHIPPED:
        path = SHIPPED[key]
        if not path.exists():
            raise InputError(
                f"shipped body '{key}' is missing from the package; rebuild it with `h4d body build`", path
            )
        return path, key
    path = Path(name_or_path).expanduser()
    if not path.exists():
        raise InputError(f"no such body model file (shipped names: {', '.join(SHIPPED)})", path)
    return path, path.stem


def _read_raw(path: Path) -> dict:
    if path.suffix == ".npz":
        try:
            arrays = load_npz(path, "body model .npz")
        except InputError as exc:
            if "pickled" in str(exc):
                raise InputError(
                    "body model .npz holds pickled objects (often a scipy-sparse J_regressor), which h4d "
                    "does not load: save it dense, or as J_regressor.data / .indices / .indptr / .shape / "
                    ".format arrays",
                    path,
                ) from None
            raise
        return _join_sparse(arrays, path)
    if path.suffix == ".pkl":
        from h4d.body.safe_pickle import RefusedGlobal, load_body_pickle

        try:
            raw = load_body_pickle(path.read_bytes())
        except RefusedGlobal as exc:
            raise InputError(
                f"refused: this .pkl asks to load {exc.qualified}, which an SMPL body file never holds "
                "(h4d reads only numpy arrays, scipy sparse matrices and chumpy arrays from a .pkl)",
                path,
            ) from None
        except (
            pickle.UnpicklingError,
            EOFError,
            ValueError,
            TypeError,
            AttributeError,
            IndexError,
            KeyError,
            MemoryError,
            OverflowError,
        ) as exc:
            raise InputError(f"not a readable pickle ({type(exc).__name__}: {exc})", path) from None
        if not isinstance(raw, dict):
            raise InputError(f"a body .pkl holds a dict of arrays, this one a {type(raw).__name__}", path)
        return raw
    raise InputError("unsupported body model file type (expected .npz or .pkl)", path)


def _join_sparse(arrays: dict[str, np.ndarray], path: Path) -> dict[str, np.ndarray]:
    """Sparse matrices stored as KEY.data/.indices/.indptr/.shape/.format -> dense KEY."""
    import scipy.sparse

    out = {k: v for k, v in arrays.items() if "." not in k}
    for key in {k.split(".")[0] for k in arrays if k.endswith(".indptr")}:
        try:
            parts = {p: arrays[f"{key}.{p}"] for p in ("data", "indices", "indptr", "shape")}
            kind = str(arrays.get(f"{key}.format", np.array("csr")))
            cls = {"csr": scipy.sparse.csr_matrix, "csc": scipy.sparse.csc_matrix}[kind]
            matrix = cls(
                (parts["data"], parts["indices"], parts["indptr"]), shape=tuple(int(s) for s in parts["shape"])
            )
            out[key] = matrix.toarray()
        except (KeyError, ValueError, TypeError, IndexError) as exc:
            raise InputError(
                f"sparse {key} is incomplete or inconsistent ({type(exc).__name__}: {exc})", path
            ) from None
    return out


def _dense(value, key: str, path: Path) -> np.ndarray:
    from h4d.body.safe_pickle import ChumpyStandIn

    if isinstance(value, ChumpyStandIn):
        try:
            return value.to_array(key)
        except ValueError as exc:
            raise InputError(str(exc), path) from None
    if hasattr(value, "toarray"):  # scipy.sparse
        return np.asarray(value.toarray())
    arr = np.asarray(value)
    if arr.dtype == object and arr.shape == ():  # a sparse matrix pickled inside an npz
        inner = arr.item()
        return np.asarray(inner.toarray() if hasattr(inner, "toarray") else inner)
    return arr


def load_body_arrays(name_or_path: str | Path) -> tuple[dict[str, np.ndarray], str]:
    """Load and validate a body file; returns (arrays, name). Adds `parents`,
    `keypoint_vertex_ids` and `part_ids` when the file does not carry them."""
    path, name = resolve_body_path(name_or_path)
    raw = _read_raw(path)
    missing = [k for k in REQUIRED_KEYS if k not in raw]
    if missing:
        raise InputError(f"body model file is missing key(s) {', '.join(missing)}", path)
    arrays = {k: _dense(raw[k], k, path) for k in REQUIRED_KEYS}
    for key in ("keypoint_vertex_ids", "part_ids", "mh_corner_ids", "mh_barycentric"):
        if key in raw:
            arrays[key] = _dense(raw[key], key, path)
    for key, value in arrays.items():
        if value.dtype == object or not (np.issubdtype(value.dtype, np.number) or value.dtype == bool):
            raise InputError(f"{key} must be a numeric array, got dtype {value.dtype}", path)
    _validate(arrays, path)
    num_vertices, num_joints = arrays["weights"].shape
    arrays["parents"] = arrays["kintree_table"][0].astype(np.int64).copy()
    arrays["parents"][0] = -1
    if "keypoint_vertex_ids" not in arrays:
        if num_vertices != 6890:
            raise InputError(
                "body model file has no keypoint_vertex_ids and is not SMPL-topology (6890 vertices)", path
            )
        arrays["keypoint_vertex_ids"] = np.array(SMPL_KEYPOINT_VERTEX_IDS)
    if "part_ids" not in arrays:
        arrays["part_ids"] = arrays["weights"].argmax(axis=1)
    return arrays, name


def _validate(a: dict[str, np.ndarray], path: Path) -> None:
    v = a["v_template"]
    if v.ndim != 2 or v.shape[1] != 3:
        raise InputError(f"v_template must be (V, 3), got {v.shape}", path)
    num_vertices = v.shape[0]
    kintree = a["kintree_table"]
    if kintree.ndim != 2 or kintree.shape[0] != 2 or kintree.shape[1] < 1:
        raise InputError(f"kintree_table must have shape (2, J), got {kintree.shape}", path)
    num_joints = kintree.shape[1]  # the skeleton decides J; every other key is checked against it
    w = a["weights"]
    if w.ndim != 2 or w.shape != (num_vertices, num_joints):
        raise InputError(
            f"weights must be ({num_vertices}, {num_joints}) (vertices x the kintree_table's joints), got {w.shape}",
            path,
        )
    shapes = {
        "shapedirs": (3, (num_vertices, 3, None)),
        "posedirs": (3, (num_vertices, 3, 9 * (num_joints - 1))),
        "J_regressor": (2, (num_joints, num_vertices)),
        "kintree_table": (2, (2, num_joints)),
        "f": (2, (None, 3)),
    }
    for key, (ndim, expect) in shapes.items():
        arr = a[key]
        if arr.ndim != ndim or any(e is not None and s != e for s, e in zip(arr.shape, expect)):
            raise InputError(
                f"{key} must have shape {tuple('*' if e is None else e for e in expect)}, got {arr.shape}", path
            )
    for key in ("v_template", "shapedirs", "posedirs", "J_regressor", "weights"):
        if not np.isfinite(a[key]).all():
            raise InputError(f"{key} contains NaN or infinite values", path)
    faces = a["f"]
    if len(faces) == 0:
        raise InputError("f has no faces", path)
    if not np.issubdtype(faces.dtype, np.integer):
        if not (np.isfinite(faces).all() and np.equal(np.mod(faces, 1), 0).all()):
            raise InputError(f"f must hold integer vertex indices, got {faces.dtype} values", path)
        a["f"] = faces = faces.astype(np.int64)
    if faces.min() < 0 or faces.max() >= num_vertices:
        raise InputError(f"f refers to vertex indices outside 0..{num_vertices - 1}", path)
    parents = a["kintree_table"][0][1:].astype(np.int64)
    if (parents < 0).any() or (parents >= np.arange(1, num_joints)).any():
        raise InputError("kintree_table parents must be existing joints that precede their children", path)
    sums = w.sum(1)
    if (w < -1e-6).any() or np.abs(sums - 1).max() > 1e-3:
        raise InputError(
            f"skinning weights must be >= 0 and sum to 1 per vertex (sums {sums.min():.4f}..{sums.max():.4f})", path
        )
    if "keypoint_vertex_ids" in a:
        ids = np.asarray(a["keypoint_vertex_ids"])
        if not np.issubdtype(ids.dtype, np.integer) or len(ids) == 0 or ids.min() < 0 or ids.max() >= num_vertices:
            raise InputError(f"keypoint_vertex_ids must be vertex indices in 0..{num_vertices - 1}", path)
