"""Observers: record variables into preallocated arrays and write run folders.

A run folder holds ``results.csv`` (``time`` + one column per recorded variable named
``component.variable``), ``results.mat`` (same data, Matlab-valid names, plus the original names)
and ``manifest.json`` (hashes, parameters, settings, versions, status, failure details).
"""

import functools
import json
import re
from pathlib import Path

import numpy as np

from . import matfile


class Recorder:
    """Record the values of a :class:`~orchestrator.algorithms.Master` every step.

    Each step copies the master's whole current value row (every Real read from the FMUs) and
    the Integer/Boolean vector into preallocated arrays (one contiguous copy each, no
    allocation); the requested columns are picked out once at the end.

    Parameters
    ----------
    master : Master
    recorded : list of (component index, ModelVariable)
        The variables reported by :meth:`data` (they must be among those the master reads).
    n_rows : int
        Number of communication points (steps + 1).
    t0, h : float
        Start time and macro step: time = t0 + row * h (exact, no accumulation).
    """

    def __init__(self, master, recorded, n_rows, t0=0.0, h=1.0):
        comps = master.system.components
        self.names = [f"{comps[ci].name}.{v.name}" for ci, v in recorded]
        self._master = master
        self._cols = []
        for ci, v in recorded:
            if v.type == "Real":
                self._cols.append(("y", master.ypos[(ci, v.name)]))
            else:
                self._cols.append(("z", master.zpos[(ci, v.name)]))
        self._dy = np.zeros((n_rows, master.ny))
        self._dz = np.zeros((n_rows, master.nz))
        self._Z = master.Z[:master.nz]
        self._has_z = master.nz > 0
        self.t0, self.h = t0, h
        self.rows = 0
        self.live = None     # a stepping kernel's result record (``n_done``), while it runs

    def record(self, row, n_done):
        """Store the values after ``n_done`` steps into row ``row``."""
        self._dy[row] = self._master.rows[n_done % self._master.R]
        if self._has_z:
            self._dz[row] = self._Z
        self.rows = row + 1

    def buffers(self):
        """The preallocated ``(rows x ny)`` Real and ``(rows x nz)`` Integer/Boolean arrays
        that :meth:`record` fills (a stepping kernel that records whole chunks writes them
        and sets :attr:`rows`)."""
        return self._dy, self._dz

    def completed(self):
        """Rows recorded for good, also while a stepping kernel runs in another thread (it
        counts them per step): rows below this are never written again, so another thread
        may read them with :meth:`data` while the run goes on."""
        live = self.live
        return max(self.rows, live.n_done + 1) if live is not None else self.rows

    def data(self, lo=0, hi=None):
        """(time, 2-D array rows x variables) of rows ``lo <= row < hi`` (default: every row
        recorded so far)."""
        n = self.rows if hi is None else hi
        out = np.empty((n - lo, len(self.names)))
        for kind, src in (("y", self._dy), ("z", self._dz)):
            js = [j for j, (k, _) in enumerate(self._cols) if k == kind]
            if js:      # one row-wise gather per kind: far cheaper than a column at a time
                out[:, js] = src[lo:n, [self._cols[j][1] for j in js]]
        return self.t0 + self.h * np.arange(lo, n), out


def write_csv(path, time, names, data):
    """``time`` + one column per name; values with 17 significant digits (round-trip exact)."""
    path = Path(path)
    with open(path, "w", encoding="utf-8", newline="\n") as f:
        _csv_header(f, names)
        _csv_rows(f, time, data)
    return path


def _csv_header(f, names):
    f.write(",".join(["time"] + list(names)) + "\n")


def _csv_rows(f, time, data):
    """Rows of results.csv: the bytes of np.savetxt(fmt="%.17g", delimiter=","), formatted a
    block of rows per %-operation (savetxt's per-row call and numpy scalars add a sizeable
    share on top of the float-to-text conversion itself; docs/benchmarks.md)."""
    table = np.column_stack([time, data]) if data.shape[1] else np.asarray(time)[:, None]
    row = ",".join(["%.17g"] * table.shape[1]) + "\n"
    for i in range(0, len(table), _CSV_BLOCK):
        block = table[i:i + _CSV_BLOCK]
        f.write((row * len(block)) % tuple(block.ravel().tolist()))


_CSV_BLOCK = 1024


class ResultsWriter:
    """A run folder written while the run goes on: ``manifest.json`` with status
    ``incomplete`` from the start, ``results.csv`` appended (header, then the rows completed
    so far) and flushed on every :meth:`flush`, so that a process that dies (``kill -9``, a
    segfault in an FMU) leaves a valid CSV of every row up to the last flush. :meth:`finish`
    appends the rest and writes ``results.mat`` and the final manifest: the same files as
    :func:`write_run_folder` (results.csv byte for byte).

    Only one thread may use a writer (the manifest's temporary file is not shared).
    """

    def __init__(self, out_dir, manifest):
        self.out = Path(out_dir)
        self.csv, self.names = None, None
        self.rows = 0
        self.time = None
        self.write_manifest(manifest)

    def write_manifest(self, manifest):
        """The interim manifest: status ``incomplete``, what results.csv holds so far."""
        m = dict(manifest, status="incomplete")
        m["results_written"] = {"rows": self.rows, "time": self.time}
        write_manifest(self.out / "manifest.json", m)

    def flush(self, names, rows):
        """Append ``rows`` = (time, data) to results.csv (opened with ``names``' header on
        the first call) and flush it to the operating system."""
        if self.csv is None:
            self.csv = open(self.out / "results.csv", "w", encoding="utf-8", newline="\n")
            self.names = list(names)
            _csv_header(self.csv, names)
        t, data = rows
        if len(t):
            _csv_rows(self.csv, t, data)
            self.rows += len(t)
            self.time = float(t[-1])
        self.csv.flush()

    def finish(self, time, names, data, manifest):
        """The final run folder: results.csv completed from row :attr:`rows` of ``time`` /
        ``data`` (or written whole when nothing was appended), results.mat, manifest.json."""
        if self.csv is None or list(names) != self.names or len(time) < self.rows:
            self.close()
            write_csv(self.out / "results.csv", time, names, data)
        else:
            _csv_rows(self.csv, time[self.rows:], data[self.rows:])
            self.close()
        write_mat(self.out / "results.mat", time, names, data)
        write_manifest(self.out / "manifest.json", manifest)
        return self.out

    def close(self):
        if self.csv is not None and not self.csv.closed:
            self.csv.close()


def matlab_names(names):
    """Map names to unique valid Matlab identifiers (letters first, [A-Za-z0-9_], <= 63)."""
    out, used = [], {"time", "variable_names", "matlab_names"}
    for n in names:
        m = re.sub(r"[^0-9A-Za-z_]", "_", n)
        if not m or not m[0].isalpha():
            m = "v_" + m
        m = m[:63]
        base, k = m, 1
        while m in used:
            suffix = f"_{k}"
            m = base[:63 - len(suffix)] + suffix
            k += 1
        used.add(m)
        out.append(m)
    return out


def write_mat(path, time, names, data):
    """results.mat: ``time``, one vector per variable, and ``names``/``matlab_names`` lists."""
    mnames = matlab_names(names)
    columns = {"time": np.asarray(time)}
    for j, m in enumerate(mnames):
        columns[m] = data[:, j]
    return matfile.write(path, columns, {"variable_names": list(names), "matlab_names": mnames})


_PACKAGES = ("newt-cosim", "fmpy", "numpy", "scipy", "pythonfmu", "defusedxml")


@functools.lru_cache(maxsize=1)
def _package_versions() -> tuple:
    """The versions, from the disk cache when the folders of ``sys.path`` are as when they
    were looked up (installing or removing a package changes its folder's mtime)."""
    import sys

    from . import diskcache
    key = None
    if diskcache.enabled():
        import hashlib
        import os
        h = hashlib.sha256(repr((_PACKAGES, sys.version)).encode())
        for p in sys.path:
            try:
                h.update(f"{p}\0{os.stat(p or '.').st_mtime_ns}\0".encode())
            except OSError:
                h.update(f"{p}\0-\0".encode())
        key = h.hexdigest()
        cached = diskcache.load("package-versions", key)
        if isinstance(cached, tuple):
            return cached
    from importlib import metadata
    out = {}
    for pkg in _PACKAGES:
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            pass
    import platform
    out["python"] = platform.python_version()
    found = tuple(out.items())
    if key is not None:
        diskcache.store("package-versions", key, found)
    return found


def package_versions():
    """Versions of the packages that determine the numbers (looked up once per process: the
    metadata scan is slow enough to add up over the runs of a sweep)."""
    return dict(_package_versions())


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    return str(o)


def write_manifest(path, manifest):
    """Write manifest.json (sorted keys, so equal content gives equal bytes)."""
    path = Path(path)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(manifest, indent=2, sort_keys=True, default=_json_default) + "\n",
                   encoding="utf-8")
    tmp.replace(path)       # atomic: a reader never sees a half-written manifest
    return path


def write_run_folder(out_dir, time, names, data, manifest):
    """Write results.csv, results.mat and manifest.json into ``out_dir`` (created)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "results.csv", time, names, data)
    write_mat(out / "results.mat", time, names, data)
    write_manifest(out / "manifest.json", manifest)
    return out
