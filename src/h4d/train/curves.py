"""The training-curve PNG written at each validation: loss terms and validation errors."""

from __future__ import annotations

from pathlib import Path

from h4d.io import atomic_path


def plot_training_curves(history: dict, path: str | Path, title: str = "") -> None:
    """history: {"train": [{"step", <loss terms>}...], "val": [{"step", "pve_mm", "mpjpe_mm", ...}...]}."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_loss, ax_val) = plt.subplots(1, 2, figsize=(11, 4))
    train = history.get("train", [])
    terms = sorted({k for row in train for k in row if k not in ("step", "lr", "windows_per_s")})
    for term in terms:
        rows = [r for r in train if term in r]
        ax_loss.plot([r["step"] for r in rows], [r[term] for r in rows], lw=1.2 if term == "total" else 0.8, label=term)
    ax_loss.set_xlabel("optimizer step")
    ax_loss.set_ylabel("training loss (running mean)")
    if train:
        ax_loss.set_yscale("log")
        ax_loss.legend(fontsize=8)
    val = history.get("val", [])
    for key, label in (("pve_mm", "PVE"), ("mpjpe_mm", "MPJPE"), ("offsets_mm", "offset L1")):
        rows = [r for r in val if key in r]
        if rows:
            ax_val.plot([r["step"] for r in rows], [r[key] for r in rows], marker="o", ms=3, label=label)
    ax_val.set_xlabel("optimizer step")
    ax_val.set_ylabel("validation error (mm)")
    if val:
        ax_val.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=100)
    plt.close(fig)
