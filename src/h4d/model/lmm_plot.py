"""Explained-variance curves of the Linear Motion Model's two PCAs, as a PNG."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from h4d.io import atomic_path
from h4d.model.lmm import LinearMotionModel


def plot_explained_variance(lmm: LinearMotionModel, path: str | Path, max_components: int = 200) -> None:
    """Cumulative explained-variance ratio Q(m) of both PCAs, with the threshold and the chosen m."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    parts = (
        ("global orientation", lmm.explained_variance_ratio_rot, lmm.threshold_rot, lmm.num_rot),
        ("body joints", lmm.explained_variance_ratio_body, lmm.threshold_body, lmm.num_body),
    )
    for ax, (title, ratio, threshold, chosen) in zip(axes, parts):
        cumulative = np.cumsum(ratio)[:max_components]
        m = np.arange(1, cumulative.shape[0] + 1)
        ax.plot(m, cumulative, lw=1.5, label="Q(m)")
        ax.bar(m, ratio[: cumulative.shape[0]], color="0.7", label="per component")
        ax.axhline(threshold, color="tab:red", ls="--", lw=1, label=f"threshold {threshold:g}")
        ax.axvline(chosen, color="tab:green", ls=":", lw=1, label=f"m = {chosen}")
        ax.set_title(f"{title} ({ratio.shape[0]}-d)")
        ax.set_xlabel("number of components m")
        ax.set_ylabel("explained variance ratio")
        ax.set_ylim(0, 1.02)
        ax.legend(loc="lower right", fontsize=8)
    fig.suptitle(f"Linear motion model: {lmm.num_windows} windows of {lmm.window_length} frames at {lmm.fps:g} fps")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    plt.close(fig)
