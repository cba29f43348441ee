"""The documents name the code as it is: docs/orchestrator.md's module table lists every module
of ``orchestrator/``, docs/architecture.md's layout table every part of the repository, and
every test file a document or a docstring points at exists."""

from __future__ import annotations

import re
from pathlib import Path

import build_fmus

ROOT = Path(__file__).resolve().parents[2]


def _table_cells(text: str, heading: str) -> str:
    """The first column of the first table after ``heading`` (joined)."""
    rest = text.split(heading, 1)[1]
    rows = re.findall(r"^\|([^|\n]*)\|", rest[rest.index("\n|"):].split("\n\n", 1)[0], re.M)
    return " ".join(rows)


def test_the_orchestrator_module_table_lists_every_module():
    text = (ROOT / "docs" / "orchestrator.md").read_text()
    named = set(re.findall(r"`([\w.]+\.(?:py|c))`", _table_cells(text, "# Orchestrator")))
    modules = {p.name for p in (ROOT / "orchestrator").iterdir() if p.suffix in (".py", ".c")}
    modules.discard("__init__.py")
    assert modules <= named, f"docs/orchestrator.md's module table lacks {sorted(modules - named)}"
    assert named <= modules, f"docs/orchestrator.md names missing modules {sorted(named - modules)}"


def test_the_architecture_layout_names_every_part():
    text = (ROOT / "docs" / "architecture.md").read_text()
    layout = _table_cells(text, "## Layout")
    parts = {p.name for p in ROOT.iterdir()
             if not p.name.startswith(".") and (p.is_dir() or p.suffix == ".py")
             and p.name not in ("build", "runs") and "egg-info" not in p.name}
    # the modules every PythonFMU FMU bundles (build_fmus.BASE_MODULES)
    parts |= {f"{m}.py" for m in build_fmus.BASE_MODULES}
    missing = sorted(p for p in parts if p not in layout)
    assert not missing, f"docs/architecture.md's layout table does not name {missing}"


def test_every_test_file_a_document_or_docstring_names_exists():
    sources = [ROOT / "README.md", *(ROOT / "docs").glob("*.md")]
    for folder in ("orchestrator", "newt_cosim", "fmus_src", "fmus_native", "tests"):
        sources += [p for p in (ROOT / folder).rglob("*") if p.suffix in (".py", ".c", ".h")]
    missing = []
    for path in sources:
        for name in re.findall(r"\btests/[\w/]+\.py\b", path.read_text(errors="replace")):
            if not (ROOT / name).is_file():
                missing.append(f"{path.relative_to(ROOT)}: {name}")
    assert not missing, missing
