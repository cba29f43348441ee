"""Run a test's helper script (a real file, checked by ruff like any other) in a fresh interpreter,
so that a crash or an abort in FMU code fails that test instead of the pytest session.

The child sees the modules the tests see: ``PYTHONPATH`` gets pytest's ``pythonpath`` entries
from ``pyproject.toml`` (the repository root for the build scripts, ``tests/doubles/`` ...) and
the script's own folder; no script edits ``sys.path``.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[2]

__all__ = ["ROOT", "child_env", "run_script"]


def child_env(*extra: Path, env: dict | None = None) -> dict:
    """``env`` (default: this process's) with ``PYTHONPATH`` = ``extra``, pytest's pythonpath
    and what was there before."""
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    entries = config["tool"]["pytest"]["ini_options"]["pythonpath"]
    out = dict(os.environ if env is None else env)
    parts = [str(p) for p in extra] + [str(ROOT / e) for e in entries]
    if out.get("PYTHONPATH"):
        parts.append(out["PYTHONPATH"])
    out["PYTHONPATH"] = os.pathsep.join(parts)
    return out


def run_script(script: Path, *args, timeout: float, prefix=(), env: dict | None = None,
               cwd=None) -> subprocess.CompletedProcess:
    """``python SCRIPT ARGS...`` (after ``prefix``, e.g. valgrind) with :func:`child_env`;
    stdout and stderr captured as text."""
    script = Path(script).resolve()
    return subprocess.run([*prefix, sys.executable, str(script), *map(str, args)],
                          capture_output=True, text=True, timeout=timeout,
                          env=child_env(script.parent, env=env), cwd=cwd)
