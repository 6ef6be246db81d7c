"""Layers only point down (docs/dev/CONTRACTS.md "Layers"): every `h4d` import in a module,
function-level ones included, names its own package or a lower layer."""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "h4d"

# Lowest first; packages in one tuple share a layer and may not import each other.
LAYERS: list[tuple[str, ...]] = [
    ("errors", "io", "config", "paths"),
    ("body",),
    ("motion", "clothing", "geometry"),
    ("data", "viz"),
    ("model",),
    ("fit",),
    ("apps",),
    ("api",),  # the Python API: a facade over the applications; the CLI calls it
    ("eval",),
    ("train",),
    ("cli",),
]
RANK = {name: rank for rank, group in enumerate(LAYERS) for name in group}


def h4d_imports(tree: ast.AST) -> list[tuple[int, str]]:
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = (
                [node.module] + [f"{node.module}.{a.name}" for a in node.names]
                if node.module == "h4d"
                else [node.module]
            )
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            continue
        found += [(node.lineno, n) for n in names if n.startswith("h4d.")]
    return found


def violations() -> list[str]:
    bad = []
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC)
        own = rel.parts[0].removesuffix(".py")
        if own == "__init__":
            continue
        assert own in RANK, f"{rel}: package '{own}' has no layer in LAYERS (add it, and to CONTRACTS.md)"
        for line, name in h4d_imports(ast.parse(path.read_text(), str(path))):
            target = name.split(".")[1]
            if target == own or target not in RANK:
                continue
            if RANK[target] > RANK[own] or (RANK[target] == RANK[own] and RANK[own] > 0):
                bad.append(f"src/h4d/{rel}:{line} ({own}) imports {name} ({target})")
    return bad


def test_every_package_has_a_layer():
    packages = {p.name for p in SRC.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    packages |= {p.stem for p in SRC.glob("*.py") if p.stem != "__init__"}
    assert packages <= set(RANK), sorted(packages - set(RANK))


def test_layers_only_point_down():
    assert violations() == []


def test_the_check_catches_an_upward_import(tmp_path):
    tree = ast.parse("def f():\n    from h4d.train.trainer import train\n")
    assert h4d_imports(tree) == [(2, "h4d.train.trainer")]


def test_npz_files_are_read_through_the_one_reader():
    """np.load appears only in h4d.io (and the stored points' memory map in data.store)."""
    allowed = {"io.py": None, "data/store.py": "mmap_mode"}
    offenders = []
    for path in sorted(SRC.rglob("*.py")):
        rel = str(path.relative_to(SRC))
        for number, line in enumerate(path.read_text().splitlines(), 1):
            if "np.load(" in line and not (rel in allowed and (allowed[rel] is None or allowed[rel] in line)):
                offenders.append(f"src/h4d/{rel}:{number}")
    assert offenders == []
