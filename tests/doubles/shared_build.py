"""One build per test run, shared by the pytest-xdist workers.

Under pytest-xdist (``-n``, as the README's test command runs) each worker is its own session,
so a session fixture runs once per worker. :func:`shared_build` lets the first worker that
needs a build make it, in a folder all workers of the run see, while the others wait on a
file lock and reuse its result; serially it is a plain build in pytest's base temp folder.
"""

from __future__ import annotations

import fcntl
import os
import pickle
from contextlib import contextmanager
from pathlib import Path


def _run_root(tmp_path_factory) -> Path:
    """The temp folder every worker of this run sees: pytest's base temp, or under pytest-xdist
    its parent (each worker's base temp is ``<run>/popen-gwN``)."""
    base = tmp_path_factory.getbasetemp()
    return base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base


@contextmanager
def _locked(path: Path):
    with open(path, "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def shared_build(tmp_path_factory, name: str, build):
    """``build(folder)`` run once per test run in ``<run>/<name>``, its (picklable) result
    returned to every session that asks, also from other xdist workers. A build that raised
    leaves no result, so the next one to ask builds again and gets the error itself."""
    root = _run_root(tmp_path_factory)
    folder = root / name
    result = folder / ".shared-build.pickle"
    with _locked(root / f"{name}.lock"):
        if result.exists():
            return pickle.loads(result.read_bytes())
        folder.mkdir(parents=True, exist_ok=True)
        value = build(folder)
        result.write_bytes(pickle.dumps(value))
        return value
