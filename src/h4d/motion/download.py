"""Fetch CMU ASF/AMC trials from the CMU mocap site (or a mirror with the same layout).

`<base>/<SS>/<SS>_<TT>.amc` and `<base>/<SS>/<SS>.asf`, written under
`<dest>/cmu/asfamc/<SS>/` (the data/cmu layout). The command line is `h4d data download cmu`
(h4d.cli.data).
"""

from __future__ import annotations

import re
import urllib.error
import urllib.request
from pathlib import Path

from tqdm import tqdm

from h4d.errors import H4DError, InputError
from h4d.io import write_bytes_atomic

DEFAULT_BASE_URL = "http://mocap.cs.cmu.edu/subjects"
# CMU's largest subject has under 100 trials; trial numbers are two digits.
MAX_TRIAL = 99


class DownloadError(H4DError):
    """The server could not be reached or refused a file."""


def _fetch(url: str, timeout: float) -> bytes | None:
    """The body of `url`, None for 404 (no such trial), DownloadError otherwise."""
    try:
        with urllib.request.urlopen(url, timeout=timeout) as response:
            return response.read()
    except urllib.error.HTTPError as exc:
        if exc.code == 404:
            return None
        raise DownloadError(f"{url}: HTTP {exc.code} {exc.reason}") from None
    except (urllib.error.URLError, OSError) as exc:
        reason = getattr(exc, "reason", exc)
        raise DownloadError(f"cannot reach {url} ({reason}); are you offline? Set --base-url to a mirror") from None


def download_cmu(
    subjects: list[str],
    dest: str | Path,
    trials: list[str] | None = None,
    base_url: str = DEFAULT_BASE_URL,
    timeout: float = 30.0,
    overwrite: bool = False,
) -> list[Path]:
    """Download the ASF and AMC files of `subjects` (e.g. ["01", "02"]) into dest/cmu/asfamc.

    trials: explicit trial ids ("01_01"); when None, trials 01, 02, ... are fetched until
    the first missing one. Returns the paths written (existing files are kept unless
    overwrite).
    """
    written: list[Path] = []
    base = base_url.rstrip("/")
    for raw in subjects:
        if not re.fullmatch(r"\d{1,3}", raw):
            raise InputError(f"subject {raw!r} must be a number like 01")
        subject = raw.zfill(2)
        folder = Path(dest) / "cmu" / "asfamc" / subject
        asf = folder / f"{subject}.asf"
        if overwrite or not asf.exists():
            body = _fetch(f"{base}/{subject}/{subject}.asf", timeout)
            if body is None:
                raise DownloadError(f"{base}/{subject}/{subject}.asf: no such subject on the server")
            _keep_if_valid(asf, body, f"{base}/{subject}/{subject}.asf")
            written.append(asf)
        wanted = [t for t in trials if t.split("_")[0] == subject] if trials else None
        numbers = [t.split("_")[1] for t in wanted] if wanted else [f"{n:02d}" for n in range(1, MAX_TRIAL + 1)]
        for number in tqdm(numbers, desc=f"CMU subject {subject}", unit="trial", leave=False):
            amc = folder / f"{subject}_{number}.amc"
            if amc.exists() and not overwrite:
                continue
            body = _fetch(f"{base}/{subject}/{subject}_{number}.amc", timeout)
            if body is None:
                if wanted:
                    raise DownloadError(f"{base}/{subject}/{subject}_{number}.amc: no such trial on the server")
                break  # end of this subject's trials
            _keep_if_valid(amc, body, f"{base}/{subject}/{subject}_{number}.amc", skeleton=asf)
            written.append(amc)
    return written


def _keep_if_valid(path: Path, body: bytes, url: str, skeleton: Path | None = None) -> None:
    """Write `body` to `path` only if it parses as what it should be (an ASF skeleton, or an
    AMC of `skeleton`): a server's error page or a cut-off transfer is never kept."""
    from h4d.motion.asfamc import read_amc, read_asf

    probe = path.with_name(f".{path.name}.download")
    try:
        probe.parent.mkdir(parents=True, exist_ok=True)
        probe.write_bytes(body)
        read_asf(probe) if skeleton is None else read_amc(probe, skeleton)
    except InputError as exc:
        raise DownloadError(
            f"{url}: the download is not a valid {'AMC' if skeleton else 'ASF'} file, not kept ({exc})"
        ) from None
    finally:
        probe.unlink(missing_ok=True)
    write_bytes_atomic(path, body)
