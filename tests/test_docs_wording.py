"""The documents describe the work by versions, dates, models and commits, never by the work
periods ("sessions") in which it was done (issue 26)."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTS = ["README.md", "RESULTS.md", "BENCHMARKS.md", "CHANGELOG.md", "CONTRACTS.md"]
FOLDERS = ["docs", "src/h4d"]
VENDORED = {"src/h4d/viz/assets/three.cjs"}  # three.js, minified, as distributed


def hits(root: Path, word: str = "session") -> list[str]:
    """file:line for every line of a checked text file that contains `word` (any case)."""
    files = [root / name for name in DOCUMENTS] + [p for f in FOLDERS for p in sorted((root / f).rglob("*"))]
    found = []
    for path in files:
        rel = path.relative_to(root).as_posix()
        if not path.is_file() or rel in VENDORED:
            continue
        data = path.read_bytes()
        if b"\0" in data:  # binary: checkpoints, pictures, arrays
            continue
        for number, line in enumerate(data.decode("utf-8", errors="replace").splitlines(), 1):
            if word in line.lower():
                found.append(f"{rel}:{number}")
    return found


def test_no_document_speaks_of_sessions():
    found = hits(ROOT)
    assert not found, "'session' in:\n" + "\n".join(found)


def test_the_check_finds_the_word(tmp_path):
    (tmp_path / "docs" / "notes").mkdir(parents=True)
    (tmp_path / "docs" / "notes" / "a.md").write_text("one\nmeasured in Session 3\n")
    (tmp_path / "README.md").write_text("sessions\n")
    (tmp_path / "docs" / "b.png").write_bytes(b"\x89PNG\0session")
    assert hits(tmp_path) == ["README.md:1", "docs/notes/a.md:2"]
