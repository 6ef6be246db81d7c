"""The dataset folder on disk, and its validated readers.

DIR/manifest.json     versions, body fingerprint, seeds, counts, input hashes
DIR/clips.npz         names, subjects, splits, sources (C,); frame_offsets (C+1,);
                      poses (F, 72), trans (F, 3) float32, all clips packed; fps
DIR/identities.npz    names, splits, outfits (I,); betas (I, 10), offsets (I, V, 3) float32
DIR/windows.npz       train (N, 2) [clip, start]; val (M, 3) [clip, start, identity];
                      per eval set S: S (W, 3), S.completion_observed (<=100, 30) bool,
                      S.retarget_pairs (P, 2)
DIR/points/S.npy      (W, 30, 8192, 3) float16, the stored evaluation inputs of set S
                      (float16: ~0.5 mm steps at 1 m, 1.5 MB per window; memory-mapped)
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from h4d.errors import InputError
from h4d.io import atomic_path, file_sha256, load_npz, own_version, save_npz_atomic, write_json_atomic, written_by

FORMAT_VERSION = 1


@dataclass
class Clips:
    names: np.ndarray  # (C,) str
    subjects: np.ndarray  # (C,) str
    splits: np.ndarray  # (C,) str: train / test / novel
    sources: np.ndarray  # (C,) str: where the motion came from
    frame_offsets: np.ndarray  # (C+1,) int64, clip c is frames [o[c], o[c+1])
    poses: np.ndarray  # (F, 72) float32
    trans: np.ndarray  # (F, 3) float32
    fps: float

    def __len__(self) -> int:
        return len(self.names)

    def lengths(self) -> list[int]:
        return np.diff(self.frame_offsets).astype(int).tolist()

    def window(self, clip: int, start: int, length: int) -> tuple[np.ndarray, np.ndarray]:
        """Poses (length, 72) with frame 0 canonical and the rest continuous from it
        (h4d.body.rotations.canonical_window), and translations (length, 3)."""
        from h4d.body.rotations import canonical_window

        first = int(self.frame_offsets[clip]) + start
        return canonical_window(self.poses[first : first + length]), self.trans[first : first + length]


@dataclass
class Identities:
    names: np.ndarray  # (I,) str
    splits: np.ndarray  # (I,) str: train / test
    outfits: np.ndarray  # (I,) str, JSON description of the outfit
    betas: np.ndarray  # (I, 10) float32
    offsets: np.ndarray  # (I, V, 3) float32, canonical clothing offsets
    # per-identity arrays of any length (e.g. the clothing pose-term basis): name -> I arrays
    extras: dict[str, list[np.ndarray]] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.names)


def save_clips(path: Path, clips: Clips) -> None:
    save_npz_atomic(
        path,
        names=clips.names.astype(str),
        subjects=clips.subjects.astype(str),
        splits=clips.splits.astype(str),
        sources=clips.sources.astype(str),
        frame_offsets=clips.frame_offsets.astype(np.int64),
        poses=clips.poses.astype(np.float32),
        trans=clips.trans.astype(np.float32),
        fps=np.float64(clips.fps),
    )


def save_identities(path: Path, ids: Identities) -> None:
    save_npz_atomic(
        path,
        names=ids.names.astype(str),
        splits=ids.splits.astype(str),
        outfits=ids.outfits.astype(str),
        betas=ids.betas.astype(np.float32),
        offsets=ids.offsets.astype(np.float32),
        **_ragged(ids.extras),
    )


def _ragged(extras: dict[str, list[np.ndarray]]) -> dict[str, np.ndarray]:
    """Per-identity arrays concatenated on axis 0, with (I+1,) row offsets."""
    out = {}
    for name, arrays in extras.items():
        arrays = [np.asarray(a) for a in arrays]
        if all(a.ndim == 0 for a in arrays):  # one scalar per identity
            out[f"extra_scalar.{name}"] = np.stack(arrays)
            continue
        out[f"extra.{name}"] = np.concatenate(arrays)
        out[f"extra_rows.{name}"] = np.concatenate([[0], np.cumsum([len(a) for a in arrays])]).astype(np.int64)
    return out


def save_points(path: Path, points: np.ndarray) -> None:
    """Write (W, T, N, 3) float16 points as a plain .npy so readers can memory-map it."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            np.save(f, np.ascontiguousarray(points, dtype=np.float16))


def save_json(path: Path, obj: dict) -> None:
    write_json_atomic(path, obj)


# ---------------------------------------------------------------------------- reading
def _load_npz(path: Path, keys: tuple[str, ...]) -> dict[str, np.ndarray]:
    return load_npz(
        path, f"dataset file {path.name}", keys, missing_hint="is this a dataset folder built by `h4d data build`?"
    )


def _check_finite(path: Path, **arrays: np.ndarray) -> None:
    for name, a in arrays.items():
        if not np.isfinite(a).all():
            raise InputError(f"'{name}' contains NaN or infinite values", path)


def load_clips(root: Path) -> Clips:
    path = root / "clips.npz"
    z = _load_npz(path, ("names", "subjects", "splits", "sources", "frame_offsets", "poses", "trans", "fps"))
    c, f = len(z["names"]), len(z["poses"])
    o = z["frame_offsets"]
    if z["poses"].ndim != 2 or z["poses"].shape[1] != 72:
        raise InputError(f"poses must be (F, 72), got {z['poses'].shape}", path)
    if z["trans"].shape != (f, 3):
        raise InputError(f"trans must be ({f}, 3), got {z['trans'].shape}", path)
    if o.shape != (c + 1,) or o[0] != 0 or o[-1] != f or np.any(np.diff(o) < 0):
        raise InputError(f"frame_offsets must be ({c + 1},) increasing from 0 to {f}", path)
    _check_finite(path, poses=z["poses"], trans=z["trans"])
    return Clips(
        z["names"],
        z["subjects"],
        z["splits"],
        z["sources"],
        o.astype(np.int64),
        z["poses"],
        z["trans"],
        float(z["fps"]),
    )


def load_identities(root: Path, num_vertices: int | None = None) -> Identities:
    path = root / "identities.npz"
    z = _load_npz(path, ("names", "splits", "outfits", "betas", "offsets"))
    n = len(z["names"])
    if z["betas"].shape != (n, 10):
        raise InputError(f"betas must be ({n}, 10), got {z['betas'].shape}", path)
    off = z["offsets"]
    if off.ndim != 3 or off.shape[0] != n or off.shape[2] != 3:
        raise InputError(f"offsets must be ({n}, V, 3), got {off.shape}", path)
    if num_vertices is not None and off.shape[1] != num_vertices:
        raise InputError(f"offsets have {off.shape[1]} vertices but the body has {num_vertices}", path)
    _check_finite(path, betas=z["betas"], offsets=off)
    extras = {}
    for key in [k for k in z if k.startswith("extra.")]:
        name = key[len("extra.") :]
        rows, data = z.get(f"extra_rows.{name}"), z[key]
        if rows is None or rows.shape != (n + 1,) or rows[0] != 0 or rows[-1] != len(data) or np.any(np.diff(rows) < 0):
            raise InputError(f"'extra_rows.{name}' must be ({n + 1},) offsets into 'extra.{name}'", path)
        extras[name] = [data[rows[i] : rows[i + 1]] for i in range(n)]
    for key in [k for k in z if k.startswith("extra_scalar.")]:
        if z[key].shape != (n,):
            raise InputError(f"'{key}' must be ({n},)", path)
        extras[key[len("extra_scalar.") :]] = [z[key][i][()] for i in range(n)]
    return Identities(z["names"], z["splits"], z["outfits"], z["betas"], off, extras)


def load_windows(root: Path) -> dict[str, np.ndarray]:
    return _load_npz(root / "windows.npz", ("train", "val"))


def load_points(root: Path, eval_set: str) -> np.ndarray:
    """Memory-mapped (W, T, N, 3) float16 stored points of an evaluation set."""
    path = root / "points" / f"{eval_set}.npy"
    if not path.is_file():
        raise InputError(f"stored points of evaluation set '{eval_set}' are missing", path)
    try:
        points = np.load(path, mmap_mode="r")
    except (ValueError, OSError, EOFError) as exc:
        raise InputError(f"unreadable or truncated .npy ({exc})", path) from exc
    if points.ndim != 4 or points.shape[-1] != 3:
        raise InputError(f"points must be (W, T, N, 3), got {points.shape}", path)
    return points


def load_manifest(root: Path) -> dict:
    path = root / "manifest.json"
    if not path.is_file():
        raise InputError("manifest.json is missing (is this a dataset folder built by `h4d data build`?)", path)
    try:
        manifest = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise InputError(f"invalid JSON: {exc.msg}", path, exc.lineno) from exc
    for key in ("format_version", "body", "seeds", "counts", "eval_sets"):
        if key not in manifest:
            raise InputError(f"missing key '{key}'", path)
    if manifest["format_version"] != FORMAT_VERSION:
        raise InputError(
            f"format_version {manifest['format_version']} ({written_by(manifest)}); this h4d ({own_version()}) "
            f"reads format {FORMAT_VERSION}: rebuild the dataset with `h4d data build`, or read it with that h4d",
            path,
        )
    if "files" in manifest:  # builds before the file records have none to check
        verify_files(root, manifest["files"])
    check_manifest_against_files(root, manifest, path)
    return manifest


def check_manifest_against_files(root: Path, manifest: dict, path: Path) -> None:
    """The manifest's numbers agree with the files they describe (an edited or mixed-up
    manifest is refused, not trusted): frame rate, window length, points per frame and the
    window counts of every split, read from the array headers and windows.npz."""
    from h4d.data.windows import WINDOW

    def bad(message: str) -> InputError:
        return InputError(f"{message}: the manifest disagrees with the dataset's files (rebuild it)", path)

    fps = manifest.get("fps", 30.0)
    if not isinstance(fps, (int, float)) or not np.isfinite(fps) or fps <= 0:
        raise bad(f"fps {fps!r} is not a frame rate")
    if manifest.get("window", WINDOW) != WINDOW:
        raise bad(f"window {manifest.get('window')!r}, but this format's windows are {WINDOW} frames")
    counts = manifest["counts"].get("windows", {}) if isinstance(manifest["counts"], dict) else None
    if not isinstance(counts, dict):
        raise bad("counts.windows is missing")
    windows_file = root / "windows.npz"
    if windows_file.is_file():
        windows = load_npz(windows_file, "the dataset's windows")
        for split, starts in windows.items():
            if "." not in split and split in counts and counts[split] != len(starts):
                raise bad(f"counts.windows.{split} is {counts[split]!r}, windows.npz holds {len(starts)}")
    per_frame = manifest.get("points", {}).get("per_frame") if isinstance(manifest.get("points"), dict) else None
    for name, spec in manifest["eval_sets"].items():
        points = root / "points" / f"{name}.npy"
        if not points.is_file():
            continue  # named by load_points when it is read
        with open(points, "rb") as f:
            try:
                version = np.lib.format.read_magic(f)
                header = (
                    np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
                )
                shape, _, _ = header(f)
            except ValueError as exc:
                raise InputError(f"not a readable .npy ({exc})", points) from None
        if len(shape) != 4 or shape[1] != WINDOW or shape[3] != 3:
            raise InputError(f"stored points must be (W, {WINDOW}, N, 3), got {shape}", points)
        if per_frame is not None and per_frame != shape[2]:
            raise bad(f"points.per_frame is {per_frame!r}, points/{name}.npy stores {shape[2]}")
        declared = spec.get("windows") if isinstance(spec, dict) else None
        for label, value in ((f"eval_sets.{name}.windows", declared), (f"counts.windows.{name}", counts.get(name))):
            if value is not None and value != shape[0]:
                raise bad(f"{label} is {value!r}, points/{name}.npy stores {shape[0]} windows")
        for task, span in (spec.get("tasks", {}) if isinstance(spec, dict) else {}).items():
            if not (isinstance(span, list) and len(span) == 2 and 0 <= span[0] <= span[1] <= shape[0]):
                raise bad(f"eval_sets.{name}.tasks.{task} is {span!r}, outside the {shape[0]} stored windows")


def _sha256(path: Path) -> str:
    return file_sha256(path)[:16]


HASHED_SUFFIXES = (".npz",)  # small files are hashed; the stored points (hundreds of MB) are sized


def file_records(root: Path) -> dict[str, dict]:
    """{relative path: {"bytes": size, "sha256": prefix (npz only)}} of every data file of a build."""
    records = {}
    for path in sorted(
        p for p in root.rglob("*") if p.is_file() and p.name != "manifest.json" and p.suffix in (".npz", ".npy")
    ):
        entry = {"bytes": path.stat().st_size}
        if path.suffix in HASHED_SUFFIXES:
            entry["sha256"] = _sha256(path)
        records[str(path.relative_to(root))] = entry
    return records


def verify_files(root: Path, records: dict[str, dict]) -> None:
    """Refuse a folder whose data files are not the ones its manifest was written with (a
    file replaced, truncated or missing: a mixed or damaged build)."""
    for name, entry in records.items():
        path = root / name
        if not path.is_file():
            raise InputError(
                f"{name} is missing: the folder does not match its manifest (rebuild it)", root / "manifest.json"
            )
        if path.stat().st_size != entry.get("bytes"):
            raise InputError(
                f"{name} has {path.stat().st_size} bytes, the manifest says {entry.get('bytes')}: the "
                "folder does not match its manifest (rebuild it)",
                path,
            )
        if "sha256" in entry and _sha256(path) != entry["sha256"]:
            raise InputError(f"{name} differs from the file the manifest was written with (rebuild the folder)", path)


def dataset_fingerprint(root: str | Path) -> str:
    """What makes two builds the same dataset: sources (input hashes), body, seeds, frame rate,
    window rules and counts from the manifest (not the folder's path or build time)."""
    import hashlib

    manifest = load_manifest(Path(root))
    keys = ("format_version", "source", "body", "pose_offsets", "fps", "window", "seeds", "points", "counts")
    identity = {k: manifest.get(k) for k in keys}
    return hashlib.sha256(json.dumps(identity, sort_keys=True, default=str).encode()).hexdigest()[:16]


def training_pose_windows(root: str | Path) -> tuple[np.ndarray, float, str]:
    """(W, 30, 72) float32 poses of the dataset's training windows (validation slice
    excluded), its fps and its body fingerprint."""
    from h4d.data.windows import WINDOW
    from h4d.body.rotations import canonical_window

    root = Path(root)
    manifest = load_manifest(root)
    clips = load_clips(root)
    windows = load_windows(root)
    if "train" not in windows:
        raise InputError("windows of split 'train' are missing", root / "windows.npz")
    train = np.asarray(windows["train"], dtype=np.int64)
    if train.ndim != 2 or train.shape[1] != 2 or len(train) == 0:
        raise InputError(f"training windows have shape {train.shape}, expected (W>0, 2)", root / "windows.npz")
    lengths = np.diff(clips.frame_offsets)
    if (
        train[:, 0].min() < 0
        or train[:, 0].max() >= len(lengths)
        or (train[:, 1] < 0).any()
        or (train[:, 1] + WINDOW > lengths[train[:, 0]]).any()
    ):
        raise InputError("training windows fall outside their clips", root / "windows.npz")
    first = clips.frame_offsets[train[:, 0]] + train[:, 1]  # (W,) first frame in the packed poses
    poses = clips.poses[first[:, None] + np.arange(WINDOW)[None]]  # (W, 30, 72)
    poses = canonical_window(poses)  # as Clips.window gives them to the dataset
    try:
        fingerprint = str(manifest["body"]["fingerprint"])
    except (KeyError, TypeError):
        raise InputError("manifest has no body fingerprint", root / "manifest.json") from None
    return poses.astype(np.float32, copy=False), float(clips.fps), fingerprint
