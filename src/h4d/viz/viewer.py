"""The 4D viewer: a static three.js page for one or more sequences (`h4d view`, the report).

Why a static page and not a server (viser): it opens from disk in any browser with no
network and no running Python, the report links straight to it, and a folder of results
can be copied off a remote machine and looked at anywhere. three.js (MIT, bundled in
h4d/viz/assets, no CDN) is loaded as a classic script and the data as a sidecar `.data.js`,
both of which browsers allow from file:// (module scripts and fetch they do not).

    write_viewer(Path("out/view.html"), [Sequence("test 0", [Layer("clothed", "mesh", verts, faces)])])

The page: play / pause, a frame slider, playback speed, a toggle per layer, sequences side
by side or overlaid, an orbit camera (drag to turn, wheel to zoom, shift-drag to pan), and
per-vertex error colours for layers that carry errors. The URL fragment drives the same
controls (`#frame=12&hide=0.clothed&errors=1`), which is how the headless-browser test and
the report's links use it.
"""

from __future__ import annotations

import base64
import json
import shutil
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from h4d.errors import InputError
from h4d.io import atomic_path, write_text_atomic
from h4d.viz.mesh_check import check_mesh_arrays

LAYER_COLOURS = {
    "clothed": "#c9a27e",
    "naked": "#8fa8d8",
    "truth": "#9aa0a6",
    "points": "#2b6cb0",
    "input": "#2b6cb0",
    "body": "#8fa8d8",
}


@dataclass
class Layer:
    """One thing drawn per frame: "mesh" (frames (T, V, 3) with faces (F, 3)) or "points"
    (frames: a list of (N_t, 3) arrays, any N_t). errors (T, V) metres, optional: per-vertex
    error against the ground truth, shown as colours."""

    name: str
    kind: str
    frames: object
    faces: np.ndarray | None = None
    errors: np.ndarray | None = None
    colour: str | None = None


@dataclass
class Sequence:
    title: str
    layers: list[Layer]
    fps: float = 30.0


def check_page_path(path: Path) -> None:
    """Every check of a viewer page's path, before the first file: nothing is written beside
    a page that cannot be written (a folder, a file in the way: h4d.io.check_output_path)."""
    from h4d.io import check_output_path

    path = check_output_path(path)
    if path.suffix.lower() not in (".html", ".htm"):
        raise InputError("the viewer is a page: give a path ending in .html", path)


def write_viewer(path: str | Path, sequences: list[Sequence], title: str = "h4d viewer") -> Path:
    """Write `path` (.html), its data (`<name>.data.js`) and three.js (`three.js`, shared by
    every page in the folder); returns the page's path."""
    path = Path(path)
    if not sequences:
        raise InputError("nothing to show: no sequences", path)
    check_page_path(path)
    data = {"title": title, "sequences": [_encode_sequence(s) for s in sequences]}
    data_file = path.with_name(path.stem + ".data.js")
    write_text_atomic(data_file, "window.H4D_DATA = " + json.dumps(data, separators=(",", ":")) + ";\n")
    _write_three(path.parent / "three.js")
    page = _PAGE.replace("{{TITLE}}", _escape(title)).replace("{{DATA}}", data_file.name)
    write_text_atomic(path, page.replace("{{SCRIPT}}", _SCRIPT))
    return path


_THREE_HEAD, _THREE_TAIL = "(function () {\nvar exports = {};\n", "\nwindow.THREE = exports;\n})();\n"


def _write_three(target: Path) -> None:
    """three's CommonJS build, run as a classic script: its `exports` become window.THREE.
    Written once per folder (every page beside it shares it)."""
    source = resources.files("h4d.viz") / "assets" / "three.cjs"
    with resources.as_file(source) as src:
        size = Path(src).stat().st_size + len(_THREE_HEAD) + len(_THREE_TAIL)
        if target.is_file() and target.stat().st_size == size:
            return
        with atomic_path(target) as tmp, open(tmp, "w", encoding="utf-8") as out, open(src, encoding="utf-8") as f:
            out.write(_THREE_HEAD)
            shutil.copyfileobj(f, out)
            out.write(_THREE_TAIL)


def _encode_sequence(seq: Sequence) -> dict:
    try:
        layers = [_encode_layer(layer) for layer in seq.layers]
    except InputError as exc:  # say which of several inputs it was
        raise InputError(f"sequence {seq.title!r}: {exc}") from None
    counts = {layer["frames"] for layer in layers}
    if len(counts) != 1:
        raise InputError(f"sequence {seq.title!r}: layers have different frame counts {sorted(counts)}")
    return {"title": seq.title, "fps": float(seq.fps), "frames": counts.pop(), "layers": layers}


def _encode_layer(layer: Layer) -> dict:
    if layer.kind not in ("mesh", "points"):
        raise InputError(f"layer {layer.name!r}: kind must be 'mesh' or 'points', got {layer.kind!r}")
    out = {"name": layer.name, "kind": layer.kind, "colour": layer.colour or LAYER_COLOURS.get(layer.name, "#888888")}
    if layer.kind == "mesh":
        frames = np.asarray(layer.frames, dtype=np.float64)
        if frames.ndim != 3 or layer.faces is None:
            raise InputError(f"mesh layer {layer.name!r} needs frames (T, V, 3) and faces, got {frames.shape}")
        faces = np.asarray(layer.faces)
        check_mesh_arrays(frames, faces, what=f"mesh layer {layer.name!r}: ")
        out.update(
            frames=int(frames.shape[0]),
            vertices=int(frames.shape[1]),
            faces=_b64(faces.astype(np.uint32)),
            **_quantised(frames.reshape(-1, 3)),
        )
        if layer.errors is not None:
            errors = np.asarray(layer.errors, dtype=np.float64)
            if errors.shape != frames.shape[:2]:
                raise InputError(
                    f"layer {layer.name!r}: errors must be (T, V) = {frames.shape[:2]}, got {errors.shape}"
                )
            top = float(np.percentile(errors, 99)) or 1e-3
            out.update(errors=_b64(np.clip(errors / top * 255, 0, 255).astype(np.uint8)), error_max_m=top)
    else:
        frames = [np.asarray(f, dtype=np.float64).reshape(-1, 3) for f in layer.frames]
        counts = np.array([len(f) for f in frames], np.uint32)
        out.update(frames=len(frames), counts=_b64(counts), **_quantised(np.concatenate(frames)))
    return out


def _quantised(xyz: np.ndarray) -> dict:
    """Positions as uint16 over their bounding box (0.2 mm steps for 10 m of motion)."""
    if not np.all(np.isfinite(xyz)):
        raise InputError("positions contain NaN or infinite values")
    low, high = xyz.min(0), xyz.max(0)
    scale = np.maximum(high - low, 1e-6) / 65535.0
    q = np.round((xyz - low) / scale).astype(np.uint16)
    return {"positions": _b64(q), "low": low.tolist(), "scale": scale.tolist()}


def _b64(array: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(array).astype(array.dtype.newbyteorder("<")).tobytes()).decode("ascii")


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


_PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{{TITLE}}</title>
<style>
 body { margin: 0; font: 13px system-ui, sans-serif; background: #f4f4f2; overflow: hidden; }
 #bar { position: fixed; left: 0; right: 0; bottom: 0; padding: 6px 10px; background: rgba(255,255,255,.92);
        display: flex; gap: 12px; align-items: center; flex-wrap: wrap; }
 #frame { flex: 1; min-width: 160px; }
 #layers label { margin-right: 8px; white-space: nowrap; }
 #titles { position: fixed; top: 6px; left: 10px; right: 10px; display: flex; justify-content: space-around; }
 #legend { position: fixed; top: 28px; right: 10px; display: none; }
</style></head>
<body>
<div id="titles"></div>
<div id="legend">error: <span style="background:linear-gradient(90deg,#2c7bb6,#ffffbf,#d7191c);padding:0 40px"></span>
 <span id="legendmax"></span></div>
<div id="bar">
 <button id="play">pause</button>
 <input id="frame" type="range" min="0" value="0">
 <span id="label">0</span>
 <label>speed <select id="speed"><option>0.25</option><option>0.5</option><option selected>1</option><option>2</option></select></label>
 <label><input id="overlay" type="checkbox"> overlaid</label>
 <label id="errorsbox"><input id="errors" type="checkbox"> error colours</label>
 <span id="layers"></span>
</div>
<script src="three.js"></script>
<script src="{{DATA}}"></script>
<script>
{{SCRIPT}}
</script>
</body></html>
"""

_SCRIPT = r"""
"use strict";
const D = window.H4D_DATA;
function bytes(b64) { const s = atob(b64); const a = new Uint8Array(s.length); for (let i = 0; i < s.length; i++) a[i] = s.charCodeAt(i); return a.buffer; }
function positions(layer) {
  const q = new Uint16Array(bytes(layer.positions)); const out = new Float32Array(q.length);
  for (let i = 0; i < q.length; i++) { const k = i % 3; out[i] = layer.low[k] + q[i] * layer.scale[k]; }
  return out;
}
function ramp(t) {  // blue - yellow - red
  const a = [0.17, 0.48, 0.71], b = [1.0, 1.0, 0.75], c = [0.84, 0.10, 0.11];
  const [p, q, u] = t < 0.5 ? [a, b, t * 2] : [b, c, (t - 0.5) * 2];
  return [p[0] + (q[0] - p[0]) * u, p[1] + (q[1] - p[1]) * u, p[2] + (q[2] - p[2]) * u];
}
const scene = new THREE.Scene(); scene.background = new THREE.Color(0xf4f4f2);
const camera = new THREE.PerspectiveCamera(35, innerWidth / innerHeight, 0.01, 200);
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(devicePixelRatio); renderer.setSize(innerWidth, innerHeight); document.body.appendChild(renderer.domElement);
scene.add(new THREE.HemisphereLight(0xffffff, 0x667788, 2.2));
const sun = new THREE.DirectionalLight(0xffffff, 1.6); sun.position.set(2, 4, 3); scene.add(sun);
const grid = new THREE.GridHelper(20, 40, 0xbbbbbb, 0xdddddd); scene.add(grid);

const frames = Math.max(...D.sequences.map(s => s.frames));
const box = new THREE.Box3();
const items = [];  // {seq, layer, object, data}
D.sequences.forEach((seq, si) => {
  const group = new THREE.Group(); scene.add(group); seq.group = group;
  seq.layers.forEach((layer, li) => {
    const pos = positions(layer); let object;
    if (layer.kind === "mesh") {
      const g = new THREE.BufferGeometry();
      g.setIndex(new THREE.BufferAttribute(new Uint32Array(bytes(layer.faces)), 1));
      g.setAttribute("position", new THREE.BufferAttribute(new Float32Array(layer.vertices * 3), 3));
      const colours = new Float32Array(layer.vertices * 3); g.setAttribute("color", new THREE.BufferAttribute(colours, 3));
      const m = new THREE.MeshStandardMaterial({ color: layer.colour, roughness: 0.8, side: THREE.DoubleSide });
      object = new THREE.Mesh(g, m);
      layer.errorBytes = layer.errors ? new Uint8Array(bytes(layer.errors)) : null;
    } else {
      const counts = new Uint32Array(bytes(layer.counts)); const starts = [0];
      for (let i = 0; i < counts.length; i++) starts.push(starts[i] + counts[i]);
      layer.counts_ = counts; layer.starts_ = starts;
      const g = new THREE.BufferGeometry();
      g.setAttribute("position", new THREE.BufferAttribute(new Float32Array(Math.max(...counts) * 3), 3));
      object = new THREE.Points(g, new THREE.PointsMaterial({ color: layer.colour, size: 0.012 }));
    }
    layer.pos_ = pos; group.add(object);
    for (let i = 0; i < pos.length; i += 3) box.expandByPoint(new THREE.Vector3(pos[i], pos[i + 1], pos[i + 2]));
    items.push({ si, li, seq, layer, object });
  });
});
const size = box.getSize(new THREE.Vector3()), centre = box.getCenter(new THREE.Vector3());
grid.position.y = box.min.y;
const spacing = Math.max(0.8, Math.min(size.x, 2.5) * 0.8 + 0.6);
let overlaid = false;
function layout() {
  D.sequences.forEach((s, i) => s.group.position.x = overlaid ? 0 : (i - (D.sequences.length - 1) / 2) * spacing);
  const titles = document.getElementById("titles");
  titles.innerHTML = D.sequences.map(s => "<b>" + s.title.replace(/</g, "&lt;") + "</b>").join(overlaid ? " + " : "");
}

// orbit camera: drag turns, wheel zooms, shift-drag pans
const target = centre.clone(); let radius = Math.max(size.y * 2.2, spacing * D.sequences.length * 1.4, 2.5), theta = 0, phi = 1.35;
function place() {
  camera.position.set(target.x + radius * Math.sin(phi) * Math.sin(theta), target.y + radius * Math.cos(phi),
                      target.z + radius * Math.sin(phi) * Math.cos(theta));
  camera.lookAt(target);
}
let drag = null;
renderer.domElement.addEventListener("pointerdown", e => drag = { x: e.clientX, y: e.clientY, pan: e.shiftKey || e.button === 2 });
addEventListener("pointerup", () => drag = null);
addEventListener("pointermove", e => {
  if (!drag) return; const dx = e.clientX - drag.x, dy = e.clientY - drag.y; drag.x = e.clientX; drag.y = e.clientY;
  if (drag.pan) { const r = new THREE.Vector3().setFromMatrixColumn(camera.matrix, 0), u = new THREE.Vector3().setFromMatrixColumn(camera.matrix, 1);
    target.addScaledVector(r, -dx * radius / 800).addScaledVector(u, dy * radius / 800); }
  else { theta -= dx * 0.008; phi = Math.min(3.0, Math.max(0.15, phi - dy * 0.008)); }
  place();
});
renderer.domElement.addEventListener("wheel", e => { radius *= Math.exp(e.deltaY * 0.001); place(); e.preventDefault(); }, { passive: false });
renderer.domElement.addEventListener("contextmenu", e => e.preventDefault());
addEventListener("resize", () => { camera.aspect = innerWidth / innerHeight; camera.updateProjectionMatrix(); renderer.setSize(innerWidth, innerHeight); });

// controls
const slider = document.getElementById("frame"), label = document.getElementById("label");
slider.max = frames - 1;
let current = 0, playing = true, speed = 1, clock = 0, showErrors = false;
function show(f) {
  current = Math.max(0, Math.min(frames - 1, f | 0));
  for (const it of items) {
    const L = it.layer, t = Math.min(current, L.frames - 1), attr = it.object.geometry.attributes.position;
    if (L.kind === "mesh") {
      attr.array.set(L.pos_.subarray(t * L.vertices * 3, (t + 1) * L.vertices * 3)); attr.needsUpdate = true;
      const useErr = showErrors && L.errorBytes;
      it.object.material.vertexColors = !!useErr; it.object.material.color.set(useErr ? "#ffffff" : L.colour);
      it.object.material.needsUpdate = true;
      if (useErr) { const c = it.object.geometry.attributes.color;
        for (let v = 0; v < L.vertices; v++) { const rgb = ramp(L.errorBytes[t * L.vertices + v] / 255); c.array.set(rgb, v * 3); }
        c.needsUpdate = true; }
      it.object.geometry.computeVertexNormals(); it.object.geometry.computeBoundingSphere();
    } else {
      const n = L.counts_[t]; attr.array.set(L.pos_.subarray(L.starts_[t] * 3, (L.starts_[t] + n) * 3));
      it.object.geometry.setDrawRange(0, n); attr.needsUpdate = true; it.object.geometry.computeBoundingSphere();
    }
  }
  slider.value = current; label.textContent = current + " / " + (frames - 1);
}
slider.addEventListener("input", () => { playing = false; document.getElementById("play").textContent = "play"; show(+slider.value); });
document.getElementById("play").addEventListener("click", e => { playing = !playing; e.target.textContent = playing ? "pause" : "play"; });
document.getElementById("speed").addEventListener("change", e => speed = +e.target.value);
document.getElementById("overlay").addEventListener("change", e => { overlaid = e.target.checked; layout(); });
const hasErrors = items.some(it => it.layer.errors);
document.getElementById("errorsbox").style.display = hasErrors ? "" : "none";
document.getElementById("errors").addEventListener("change", e => {
  showErrors = e.target.checked; document.getElementById("legend").style.display = showErrors ? "block" : "none";
  const top = Math.max(...items.filter(it => it.layer.errors).map(it => it.layer.error_max_m));
  document.getElementById("legendmax").textContent = "0 - " + (top * 1000).toFixed(0) + " mm"; show(current); });
const layerBox = document.getElementById("layers");
for (const it of items) {
  const id = it.si + "." + it.layer.name, l = document.createElement("label");
  l.innerHTML = '<input type="checkbox" checked data-layer="' + id + '"> ' + (D.sequences.length > 1 ? (it.si + 1) + ": " : "") + it.layer.name;
  l.firstChild.addEventListener("change", e => { it.object.visible = e.target.checked; });
  layerBox.appendChild(l);
}
// the URL fragment drives the same controls: #frame=N&hide=SEQ.LAYER,...&errors=1&overlay=1&yaw=DEG
function fromHash() {
  const p = new URLSearchParams(location.hash.slice(1));
  if (p.has("yaw")) { theta = +p.get("yaw") * Math.PI / 180; place(); }
  if (p.has("overlay")) { const o = document.getElementById("overlay"); o.checked = p.get("overlay") === "1"; o.dispatchEvent(new Event("change")); }
  if (p.has("errors")) { const o = document.getElementById("errors"); o.checked = p.get("errors") === "1"; o.dispatchEvent(new Event("change")); }
  for (const id of (p.get("hide") || "").split(",").filter(Boolean)) {
    const box = layerBox.querySelector('input[data-layer="' + id + '"]');
    if (!box) { console.warn("no layer " + id); continue; }
    box.checked = false; box.dispatchEvent(new Event("change"));
  }
  if (p.has("frame")) { slider.value = p.get("frame"); slider.dispatchEvent(new Event("input")); }
}
layout(); place(); show(0); fromHash();
addEventListener("hashchange", fromHash);
let last = performance.now();
function tick(now) {
  const fps = D.sequences[0].fps;
  if (playing) { clock += (now - last) / 1000 * speed * fps; if (clock >= 1) { show((current + Math.floor(clock)) % frames); clock %= 1; } }
  last = now; renderer.render(scene, camera); requestAnimationFrame(tick);
}
requestAnimationFrame(tick);
window.h4dViewer = { show, frames, ready: true };
"""
