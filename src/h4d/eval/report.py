"""Benchmark results -> markdown tables laid out like the paper's (Table 1 I-III, the
noise study of Fig. 6, Table 4's run times), a noise-curve PNG and the JSON."""

from __future__ import annotations

import json
from pathlib import Path

from h4d.io import write_text_atomic

BODY = [("PVE", "pve_mm"), ("MPJPE", "mpjpe_mm"), ("PA-MPJPE", "pa_mpjpe_mm"), ("Accel err", "accel_error_mm")]


def _table(rows: dict[str, dict], columns: list[tuple[str, str]], first: str = "method") -> str:
    head = f"| {first} | " + " | ".join(c for c, _ in columns) + " | windows |"
    lines = [head, "|" + " --- |" * (len(columns) + 2)]
    for name, values in rows.items():
        cells = [_fmt(values.get(key)) for _, key in columns]
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {values.get('windows', '')} |")
    return "\n".join(lines)


def _fmt(value) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.3f}" if abs(value) < 1 else f"{value:.1f}"
    return str(value)


def ablation_markdown(study: dict) -> str:
    """The ablation table: one row per checkpoint (body recovery, clothed surface, noise)."""
    rows = study["rows"]
    sigmas = sorted({s for r in rows.values() for s in r.get("noise", {})}, key=float)
    head = [
        "model",
        "checkpoint",
        "PVE",
        "MPJPE",
        "PA-MPJPE",
        "Accel err",
        "offsets L1",
        "IoU",
        "Chamfer-L1",
        "clothed v. err",
    ] + [f"PVE σ={s}" for s in sigmas]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for path, r in rows.items():
        rec, surf = r["recovery"], r["surface"]
        cells = [r["name"], f"`{path}`"] + [
            _fmt(rec.get(k)) for k in ("pve_mm", "mpjpe_mm", "pa_mpjpe_mm", "accel_error_mm", "offsets_mm")
        ]
        cells += [_fmt(surf.get(k)) for k in ("iou", "chamfer_l1_mm", "clothed_vertex_error_mm")]
        cells += [_fmt(r.get("noise", {}).get(s, {}).get("pve_mm")) for s in sigmas]
        lines.append("| " + " | ".join(cells) + " |")
    first = next(iter(rows.values()), {})
    counts = (
        f"recovery on {first.get('recovery', {}).get('windows', 0)} windows, the surface on "
        f"{first.get('surface', {}).get('windows', 0)}"
    )
    if sigmas:
        counts += f", noise (auto-decoding the completion input) on {first['noise'][sigmas[0]].get('windows', 0)} per σ"
    return "\n".join([f"### Ablations (split `{study['split']}`; {counts})", "", *lines, ""])


def markdown(results: dict) -> str:
    m = results["machine"]
    parts = [
        f"# CMU-Open4D benchmark: `{results['checkpoint']}` (stage {results['stage']})",
        "",
        f"Machine: {m['device']} ({m['processor']}), {m['threads']} torch thread(s), "
        f"{m['matmul_gflops']} GFLOP/s fp32 matmul, torch {m['torch']}. Body metrics in mm; "
        "Chamfer-L1 in mm, Chamfer-L2 in cm² (both halved sums, REFERENCE.md).",
        "",
        f"Options: `{json.dumps(results['options'])}`",
        "",
    ]
    for split, tasks in results["splits"].items():
        if not tasks:
            continue
        parts += [f"## Split `{split}`", ""]
        if "reconstruction" in tasks:
            r = tasks["reconstruction"]
            parts += [
                "### I. 4D reconstruction (clothed mesh)",
                "",
                _table(
                    {"H4D feed-forward": r["surface"]},
                    [
                        ("IoU", "iou"),
                        ("Chamfer-L1", "chamfer_l1_mm"),
                        ("Chamfer-L2", "chamfer_l2_cm2"),
                        ("accuracy", "accuracy_mm"),
                        ("completeness", "completeness_mm"),
                    ],
                ),
                "",
                "Naked body with the true translation removed (the network's input frame) vs estimated "
                "from the points (world frame):",
                "",
                _table(
                    {"true centring": r["body_true_centring"], "estimated centring": r["body_estimated_centring"]},
                    BODY + [("translation err", "translation_error_mm")],
                    "input",
                ),
                "",
            ]
        rows = {}
        if "recovery" in tasks:
            rows.update({k: v for k, v in tasks["recovery"].items() if isinstance(v, dict)})
        if "retargeting" in tasks:
            rows.update({f"retargeting: {k}": v for k, v in tasks["retargeting"].items() if isinstance(v, dict)})
        if rows:
            parts += [
                "### II. Shape & motion recovery (feed-forward) and motion retargeting",
                "",
                _table(rows, BODY + [("clothed v. err", "clothed_vertex_error_mm")]),
                "",
            ]
        rows = {}
        for task, label in (("completion", "temporal completion"), ("prediction", "future prediction")):
            if task in tasks:
                rows.update({f"{label}: {k}": v for k, v in tasks[task].items() if isinstance(v, dict)})
        if rows:
            parts += [
                "### III. Temporal completion (unobserved frames) and future prediction (frames 20-29)",
                "",
                _table(rows, BODY + [("Accel", "accel_mm")]),
                "",
            ]
        if "spatial" in tasks:
            parts += [
                "### Spatial completion (one orbiting depth image per frame; full clothed mesh and naked body)",
                "",
                _table(
                    {k: v for k, v in tasks["spatial"].items() if isinstance(v, dict)},
                    [("IoU", "iou"), ("Chamfer-L1", "chamfer_l1_mm")] + BODY,
                ),
                "",
            ]
        if "noise" in tasks:
            noise = {k: v for k, v in tasks["noise"].items() if isinstance(v, dict)}
            methods = sorted({m for v in noise.values() for m in v})
            lines = [
                "| σ (mm) | " + " | ".join(f"{m} PVE" for m in methods) + " |",
                "|" + " --- |" * (len(methods) + 1),
            ]
            for sigma, by_method in noise.items():
                lines.append(
                    f"| {sigma} | " + " | ".join(_fmt(by_method.get(m, {}).get("pve_mm")) for m in methods) + " |"
                )
            parts += [
                "### Noise robustness (completion input + Gaussian noise; PVE on unobserved frames)",
                "",
                "\n".join(lines),
                "",
            ]
        if "sequences" in tasks:
            parts += [
                "### Sequences longer than a window (90 frames; windows cross-faded over the overlap, or cut)",
                "",
                _table(
                    {k: v for k, v in tasks["sequences"].items() if isinstance(v, dict)},
                    BODY + [("Accel err at seams", "seam_accel_error_mm"), ("elsewhere", "other_accel_error_mm")],
                ),
                "",
            ]
        if "novel" in tasks:
            parts += [
                "### Novel motions: auto-decoding against feed-forward and the per-frame fit",
                "",
                _table({k: v for k, v in tasks["novel"].items() if isinstance(v, dict)}, BODY),
                "",
            ]
        if "captures" in tasks:
            parts += [
                "### Depth recordings (a room, 1-4 depth cameras, sensor noise): segmentation and reconstruction",
                "",
                _table(
                    {k: v for k, v in tasks["captures"].items() if isinstance(v, dict)},
                    [
                        ("precision", "precision"),
                        ("recall", "recall"),
                        ("worst frame's recall", "frame_recall_min"),  # mean over windows of each one's lowest
                        ("segment s / frame", "segment_s_per_frame"),
                    ]
                    + BODY
                    + [
                        ("IoU", "iou"),
                        ("fitted PVE", "fit_pve_mm"),
                        ("fitted MPJPE", "fit_mpjpe_mm"),
                        ("fitted PA-MPJPE", "fit_pa_mpjpe_mm"),
                        ("fitted IoU", "fit_iou"),
                    ],
                ),
                "",
            ]
        if "runtime" in tasks:
            r = tasks["runtime"]
            parts += [
                "### Run time (Table 4)",
                "",
                "| forward s / window | fitting s / window |",
                "| --- | --- |",
                f"| {r['forward_s']:.3f} (median of {r['forward_windows']}) | {r['fitting_s']:.1f} "
                f"(median of {r['fitting_windows']}) |",
                "",
            ]
        seconds = {t: v.get("seconds") for t, v in tasks.items() if isinstance(v, dict)}
        parts += [f"Task wall times (s): `{json.dumps(seconds)}`", ""]
    if "ablations" in results:
        parts += [ablation_markdown(results["ablations"])]
    return "\n".join(parts)


def noise_plot(results: dict, path: Path) -> Path | None:
    """PVE against σ per method and split (Fig. 6 left); None when no noise task ran."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    series = []
    for split, tasks in results["splits"].items():
        noise = {k: v for k, v in tasks.get("noise", {}).items() if isinstance(v, dict)}
        methods = sorted({m for v in noise.values() for m in v})
        for method in methods:
            sigmas = [float(s) for s in noise if method in noise[s]]
            series.append((f"{method} ({split})", sigmas, [noise[f"{s:g}"][method]["pve_mm"] for s in sigmas]))
    study = results.get("ablations", {})
    for row in study.get("rows", {}).values():
        if row.get("noise"):
            sigmas = sorted(row["noise"], key=float)
            series.append(
                (
                    f"{row['name']} ({study['split']})",
                    [float(s) for s in sigmas],
                    [row["noise"][s]["pve_mm"] for s in sigmas],
                )
            )
    if not series:
        return None
    fig, ax = plt.subplots(figsize=(5, 3.5), dpi=120)
    for label, x, y in series:
        ax.plot(x, y, marker="o", label=label)
    ax.set_xlabel("input noise σ (mm)")
    ax.set_ylabel("PVE on unobserved frames (mm)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    from h4d.io import atomic_path

    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
    return path


def write_report(results: dict, out: Path) -> list[Path]:
    """out/benchmark.json, out/benchmark.md and out/noise.png (when the noise task ran)."""
    out.mkdir(parents=True, exist_ok=True)
    from h4d.io import write_json_atomic

    write_json_atomic(out / "benchmark.json", results)
    write_text_atomic(out / "benchmark.md", markdown(results) + "\n")
    written = [out / "benchmark.json", out / "benchmark.md"]
    plot = noise_plot(results, out / "noise.png")
    return written + ([plot] if plot else [])
