"""The folder import rules (``*/ruff.toml``, TID251) are complete: each banned list is exactly the
set of modules its folder must not import, derived here from the tree, and ruff really refuses an
import of every one of them in that folder. A new FMU module, build script or top-level
``newt_cosim`` module fails this test until the lists name it. Also: every ``fmus_src`` FMU
module is installed (``py-modules`` in pyproject.toml)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[2]
BUILD_SCRIPTS = {"build_fmus", "build_native"}


def _fmu_modules() -> set[str]:
    return {p.stem for p in (ROOT / "fmus_src").glob("newt_fmu_*.py")}


def _application_modules() -> set[str]:
    """``newt_cosim.<name>`` of every module and sub-package of the application but the study
    engine itself (and the package's own ``__init__``/``__main__``)."""
    out = set()
    for p in (ROOT / "newt_cosim").iterdir():
        if p.suffix == ".py" and p.stem not in ("__init__", "__main__"):
            out.add(f"newt_cosim.{p.stem}")
        elif p.is_dir() and (p / "__init__.py").is_file() and p.name != "study":
            out.add(f"newt_cosim.{p.name}")
    return out


EXPECTED = {
    "orchestrator": {"newt_cosim", "newt_physics"} | BUILD_SCRIPTS | _fmu_modules(),
    "newt_cosim/study": {"newt_physics"} | BUILD_SCRIPTS | _fmu_modules() | _application_modules(),
    "newt_cosim": BUILD_SCRIPTS,
}


def _banned(folder: str) -> dict:
    config = tomllib.loads((ROOT / folder / "ruff.toml").read_text())
    return config["lint"]["flake8-tidy-imports"]["banned-api"]


@pytest.mark.parametrize("folder", sorted(EXPECTED))
def test_the_banned_list_is_exactly_what_the_folder_must_not_import(folder):
    banned = set(_banned(folder))
    assert not EXPECTED[folder] - banned, f"{folder}/ruff.toml misses {EXPECTED[folder] - banned}"
    assert not banned - EXPECTED[folder], f"{folder}/ruff.toml bans {banned - EXPECTED[folder]}, " \
                                          "which is no module of the tree"
    assert all(entry.get("msg") for entry in _banned(folder).values())


@pytest.mark.parametrize("folder", sorted(EXPECTED))
def test_ruff_refuses_each_banned_import_in_the_folder(folder):
    """One probe file (given on stdin, named as if in the folder) importing every name: one
    TID251 diagnostic per import line."""
    names = sorted(EXPECTED[folder])
    probe = "".join(f"import {name}\n" for name in names)
    proc = subprocess.run(
        [sys.executable, "-m", "ruff", "check", "--select", "TID251", "--output-format", "json",
         "--stdin-filename", str(ROOT / folder / "_import_probe.py"), "-"],
        input=probe, capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.returncode in (0, 1), proc.stderr
    lines = sorted(d["location"]["row"] for d in json.loads(proc.stdout) if d["code"] == "TID251")
    assert lines == list(range(1, len(names) + 1)), (folder, proc.stdout[-2000:])


def test_every_fmu_module_is_installed():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert set(config["tool"]["setuptools"]["py-modules"]) == _fmu_modules()
