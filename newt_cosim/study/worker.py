"""Runs in a worker process: expand, simulate, KPIs; a batch of runs per task; the process's
SSP copy and its :class:`~orchestrator.reuse.RunCache` (extracted folders, checked systems,
reset FMU instances and the master's compiled plans kept between the runs of a study)."""

from __future__ import annotations

import contextlib
import math
import os
import platform
import tempfile
import time

from .application import load_application
from .errors import KPIUnavailable
from .expressions import generic_kpi
from .table import STATUS_FAILED, STATUS_OK

_SSP_CACHE: dict[str, str] = {}
# this process's RunCache, reused by every run of a study (created by the first run, closed by
# close_worker_cache at the end of the study: instances freed, folders removed)
_EXTRACTION: list = []


def _extraction_cache():
    from orchestrator.reuse import RunCache

    if not _EXTRACTION or _EXTRACTION[0].closed:
        _EXTRACTION[:] = [RunCache()]
    return _EXTRACTION[0]


def close_worker_cache() -> int:
    """Free this process's kept FMU instances and delete its extracted folders (Dask
    ``client.run`` at the end of a study); returns how many leases reused a folder."""
    if not _EXTRACTION:
        return 0
    cache = _EXTRACTION.pop()
    cache.close()
    return cache.reuses


def _local_system(task, data):
    """Path of the SSP on this worker: the task's path, or the scattered bytes cached once."""
    if data is None:
        return task["system"]
    from orchestrator.archive import sha256_file

    sha = task["system_sha256"]
    path = _SSP_CACHE.get(sha)
    if path is None or not os.path.exists(path):
        path = os.path.join(tempfile.gettempdir(), f"sweep-{sha[:16]}.ssp")
        if not os.path.exists(path) or sha256_file(path) != sha:
            tmp = path + f".{os.getpid()}"
            with open(tmp, "wb") as fh:
                fh.write(data)
            os.replace(tmp, path)
        _SSP_CACHE[sha] = path
    return path


@contextlib.contextmanager
def crash_record(path):
    """While a run is in this worker: its breadcrumbs in ``path`` (what it is doing:
    :mod:`orchestrator.breadcrumbs`) and Python's fault handler writing to ``path.fault``
    (the fatal signal), so that if an FMU takes the process down the client can name the
    component, the call, the time and the signal (:func:`crash_cause`). Removed when the run
    returns. Yields the breadcrumb path for ``simulate`` (None: no record)."""
    import faulthandler

    from orchestrator.breadcrumbs import Breadcrumbs

    fault = None
    try:
        if path is not None:
            os.makedirs(os.path.dirname(path), exist_ok=True)
            crumbs = Breadcrumbs(path)
            crumbs.mark("preparing the run (the application's expand and pre-step)")
            crumbs.close()
            fault = open(path + ".fault", "w")
    except OSError:     # no record, the run itself is not affected
        path = None
    was_enabled = faulthandler.is_enabled()
    if fault is not None:
        exit_at_once()
        faulthandler.enable(file=fault, all_threads=True)
    try:
        yield path
    finally:
        if fault is not None:
            faulthandler.disable()
            if was_enabled:
                faulthandler.enable()
            fault.close()
            for f in (path, path + ".fault"):
                with contextlib.suppress(OSError):
                    os.unlink(f)


_EXIT_AT_ONCE: list = []


def exit_at_once():
    """Make an exit() in this process end it at once with its status (glibc ``on_exit``
    with ``_exit`` as the handler, registered last, so it runs first): an FMU that calls
    exit() in a Dask worker would otherwise run the process's exit handlers from its own
    thread, which deadlocked the worker (it neither finished the run nor died). Once per
    process; without glibc nothing changes."""
    if _EXIT_AT_ONCE:
        return
    import ctypes

    try:
        libc = ctypes.CDLL(None)
        libc.on_exit(libc._exit, None)     # _exit(status, arg): the status is its argument
        _EXIT_AT_ONCE.append(True)
    except (OSError, AttributeError):
        _EXIT_AT_ONCE.append(False)


#: first line of Python's fault handler report -> signal name
FATAL_SIGNALS = {"Segmentation fault": "SIGSEGV", "Aborted": "SIGABRT", "Bus error": "SIGBUS",
                 "Floating-point exception": "SIGFPE", "Floating point exception": "SIGFPE",
                 "Illegal instruction": "SIGILL"}


def crash_cause(path) -> str | None:
    """What :func:`crash_record` left at ``path`` after the worker process died, as words:
    "SIGSEGV (Segmentation fault) in fmi2DoStep of component 'F' at t=0.5 (stepping)"; None
    when the run never started there (no record). Removes the record."""
    from orchestrator.breadcrumbs import describe, read

    if path is None:
        return None
    where = read(path)
    try:
        with open(path + ".fault", errors="replace") as fh:
            first = fh.readline().strip()
    except OSError:
        first = ""
    for f in (path, path + ".fault"):
        with contextlib.suppress(OSError):
            os.unlink(f)
    if where is None:
        return None
    text = first.removeprefix("Fatal Python error: ")
    sig = FATAL_SIGNALS.get(text)
    how = (f"the worker process died of {sig} ({text})" if sig else
           f"the worker process died ({text})" if text else
           "the worker process ended without a fatal signal (exit() or SIGKILL)")
    return f"{how} {describe(where)}"


def execute_batch(tasks: list[dict], system_data: bytes | None = None) -> list[dict]:
    """:func:`execute_run` for each task, in order, in this process (one Dask task per batch:
    the scheduling cost is paid once for all of them); one row per task. A worker that dies
    in one of them loses the batch's rows: the client finds which run it was from the runs'
    crash records and runs the others again (:func:`~.dispatch.run_tasks`)."""
    return [execute_run(t, system_data) for t in tasks]


def execute_run(task: dict, system_data: bytes | None = None) -> dict:
    """Run one co-simulation and its KPIs; never raises (errors go into the row).

    ``task``: ``application``, ``system`` (path), ``system_sha256``, ``run`` (parameter_set,
    scenario, pre, pre_options, simulation, fixed, params), ``kpis``, ``key``, ``index``,
    ``run_dir`` (None unless --keep-runs), ``breadcrumbs`` (optional: the path of the
    :func:`crash_record`). ``system_data``: the SSP bytes for workers that do not share the
    client's file system.
    """
    with crash_record(task.get("breadcrumbs")) as crumbs:
        return _execute_run(task, system_data, crumbs)


def _execute_run(task, system_data, crumbs):
    import logging

    from orchestrator import Settings, simulate

    t0 = time.perf_counter()
    row = {"run": task["index"], "key": task["key"], **task["run"]["params"], "status": STATUS_OK,
           "error": "", "notes": "", "worker": f"{platform.node()}:{os.getpid()}"}
    kpis = {k: math.nan for k in task["kpis"]}
    logging.getLogger("orchestrator").setLevel(logging.CRITICAL)  # errors go into the row
    try:
        app = load_application(task["application"])
        plan = app.expand(task["run"])
        row.update({f"pre.{k}": v for k, v in plan.columns.items()})
        settings = Settings.from_keywords(**plan.simulate).replace(
            progress=False, raise_on_failure=False, out_dir=task.get("run_dir"),
            cache=_extraction_cache(), breadcrumbs=crumbs)
        res = simulate(_local_system(task, system_data), settings)
        if res.status != "ok":
            f = res.manifest.get("failure") or {}
            row["status"] = STATUS_FAILED
            row["error"] = f"{f.get('type', 'error')}: {f.get('message', res.status)}"
        else:
            ctx = {**plan.context, "parameters": {k: v["value"] for k, v in
                                                  res.manifest["parameters"].items()},
                   "run": task["run"]}
            notes = []
            for name in task["kpis"]:
                fn = app.kpi(name)
                try:
                    kpis[name] = float(fn(res, ctx) if fn is not None else generic_kpi(name, res))
                except KPIUnavailable as exc:
                    notes.append(f"{name}: {exc}")
            row["notes"] = "; ".join(notes)
    except Exception as exc:  # noqa: BLE001 - a failing run is a row, not the end of the sweep
        row.update({f"pre.{k}": v for k, v in (getattr(exc, "columns", None) or {}).items()})
        row["status"] = STATUS_FAILED
        row["error"] = f"{type(exc).__name__}: {exc}"
    row.update(kpis)
    row["wall_time_s"] = round(time.perf_counter() - t0, 6)
    return row
