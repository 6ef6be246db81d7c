"""The main job's report as one self-contained HTML page (`h4d run`): sections of metric
tables, pictures and links to viewer pages, all relative to the report folder (no network,
no CDN: it opens from disk)."""

from __future__ import annotations

import html
import os
from dataclasses import dataclass, field
from pathlib import Path

from h4d.io import write_text_atomic


@dataclass
class Section:
    title: str
    text: str = ""  # one paragraph, plain text
    metrics: dict[str, dict[str, float]] = field(default_factory=dict)  # method -> metric -> value
    pictures: list[Path] = field(default_factory=list)
    links: dict[str, Path] = field(default_factory=dict)  # label -> file (viewer page, exports)


METRIC_NAMES = {
    "pve_mm": "PVE (mm)",
    "mpjpe_mm": "MPJPE (mm)",
    "pa_mpjpe_mm": "PA-MPJPE (mm)",
    "accel_error_mm": "accel. error (mm)",
    "iou": "IoU",
    "chamfer_l1_mm": "Chamfer-L1 (mm)",
    "clothed_vertex_error_mm": "clothed vertex error (mm)",
    "seconds": "time (s)",
}


def write_html_report(out_dir: str | Path, title: str, intro: str, sections: list[Section], footer: str = "") -> Path:
    out_dir = Path(out_dir)
    rel = lambda p: html.escape(os.path.relpath(Path(p), out_dir))  # noqa: E731
    parts = [
        f"<!doctype html><html lang='en'><head><meta charset='utf-8'><title>{html.escape(title)}</title>",
        "<style>body{font:14px system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}"
        "table{border-collapse:collapse;margin:.6em 0}td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}"
        "th:first-child,td:first-child{text-align:left}img{max-width:100%;margin:.4em 0;border:1px solid #eee}"
        "h2{margin-top:1.8em;border-bottom:1px solid #ddd}.links a{margin-right:1.2em}</style></head><body>",
        f"<h1>{html.escape(title)}</h1><p>{html.escape(intro)}</p>",
    ]
    if sections:
        parts.append(
            "<p>" + " · ".join(f"<a href='#s{i}'>{html.escape(s.title)}</a>" for i, s in enumerate(sections)) + "</p>"
        )
    for i, s in enumerate(sections):
        parts.append(f"<h2 id='s{i}'>{html.escape(s.title)}</h2>")
        if s.text:
            parts.append(f"<p>{html.escape(s.text)}</p>")
        if s.metrics:
            names = [k for k in METRIC_NAMES if any(k in row for row in s.metrics.values())]
            names += sorted({k for row in s.metrics.values() for k in row} - set(names))
            parts.append(
                "<table><tr><th>method</th>"
                + "".join(f"<th>{html.escape(METRIC_NAMES.get(n, n))}</th>" for n in names)
                + "</tr>"
            )
            for method, row in s.metrics.items():
                cells = "".join(f"<td>{_fmt(row.get(n))}</td>" for n in names)
                parts.append(f"<tr><td>{html.escape(method)}</td>{cells}</tr>")
            parts.append("</table>")
        if s.links:
            parts.append(
                "<p class='links'>"
                + "".join(f"<a href='{rel(p)}'>{html.escape(label)}</a>" for label, p in s.links.items())
                + "</p>"
            )
        for picture in s.pictures:
            parts.append(f"<div><img src='{rel(picture)}' alt='{html.escape(Path(picture).stem)}'></div>")
    if footer:
        parts.append(f"<hr><p><small>{html.escape(footer)}</small></p>")
    parts.append("</body></html>\n")
    page = out_dir / "index.html"
    write_text_atomic(page, "\n".join(parts))
    return page


def _fmt(value) -> str:
    if value is None:
        return "–"
    value = float(value)
    return f"{value:.3f}" if abs(value) < 10 else f"{value:.1f}"
