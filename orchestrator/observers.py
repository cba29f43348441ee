"""Observers of a run (what every algorithm reports to: :class:`Observer`), the one that
records the results (:class:`Recorder`), and the writers of run folders.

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


class Layout:
    """Where the recorded variables are in the value rows an algorithm hands its observers.

    ``names``: ``component.variable`` per recorded variable; ``cols``: per name ``("y", j)``
    (column j of the Real row) or ``("z", j)`` (of the Integer/Boolean row); ``ny``, ``nz``:
    the rows' lengths."""

    def __init__(self, names, cols, ny, nz):
        self.names, self.cols, self.ny, self.nz = list(names), list(cols), ny, nz

    @classmethod
    def of(cls, system, recorded, ypos, zpos, ny, nz):
        """The layout of ``recorded`` (component index, ModelVariable) in an algorithm's rows
        (``ypos`` / ``zpos``: (component index, name) -> column)."""
        comps = system.components
        names = [f"{comps[ci].name}.{v.name}" for ci, v in recorded]
        cols = [("y", ypos[(ci, v.name)]) if v.type == "Real" else ("z", zpos[(ci, v.name)])
                for ci, v in recorded]
        return cls(names, cols, ny, nz)

    def pick(self, Y, Z):
        """(rows x recorded variables) from Real rows ``Y`` and Integer/Boolean rows ``Z``."""
        out = np.empty((len(Y), len(self.names)))
        for kind, src in (("y", Y), ("z", Z)):
            js = [j for j, (k, _) in enumerate(self.cols) if k == kind]
            if js:      # one row-wise gather per kind: far cheaper than a column at a time
                out[:, js] = src[:, [self.cols[j][1] for j in js]]
        return out


class Observer:
    """What every algorithm tells the observers of a run (libcosim's ``observer``); each hook
    is optional. The algorithm calls, in this order: :meth:`start` once, then :meth:`samples`
    (one or more accepted communication points at a time, the first one the state after
    initialisation) and :meth:`rolled_back` (a step was rejected and every component restored
    to its start) as they happen, then :meth:`finish`."""

    def start(self, layout, t0, n_rows=None, grid=None):
        """``layout``: :class:`Layout`; ``n_rows``: the communication points the run will have
        (fixed step), else None; ``grid``: ``(t0, h)`` when time = t0 + row * h exactly."""

    def samples(self, t, Y, Z):
        """Accepted points at times ``t`` (array); ``Y`` / ``Z``: their Real and
        Integer/Boolean rows in the layout's columns (views: copy what you keep)."""

    def rolled_back(self, t, step, reason):
        """An attempted step of ``step`` s from ``t`` was rejected (``reason``: the limiting
        connection, or ``'discard'``) and every component is back at ``t``; points after
        ``t`` seen so far are void."""

    def finish(self):
        """The run ended (completed, failed or interrupted)."""


class Observers(Observer):
    """Several observers fed as one, in order."""

    def __init__(self, observers):
        self.all = list(observers)

    def start(self, layout, t0, n_rows=None, grid=None):
        for o in self.all:
            o.start(layout, t0, n_rows, grid)

    def samples(self, t, Y, Z):
        for o in self.all:
            o.samples(t, Y, Z)

    def rolled_back(self, t, step, reason):
        for o in self.all:
            o.rolled_back(t, step, reason)

    def finish(self):
        for o in self.all:
            o.finish()


class Recorder(Observer):
    """The run's results: the observer that records every accepted point into preallocated
    arrays (each point one contiguous copy of the algorithm's Real row and Integer/Boolean
    row, no allocation; storage doubles when a variable-step run outgrows it); the requested
    columns are picked out once at the end.

    A stepping kernel may write whole chunks straight into :meth:`buffers` and set
    :attr:`rows` (the fixed-step C kernel does); another thread may read the rows below
    :meth:`completed` with :meth:`data` while the run goes on.
    """

    def __init__(self):
        self.layout, self.names = None, []
        self.rows = 0
        self.rollbacks = 0
        self.live = None     # a stepping kernel's result record (``n_done``), while it runs

    def start(self, layout, t0, n_rows=None, grid=None):
        self.layout, self.names = layout, layout.names
        cap = n_rows if n_rows is not None else 1024
        self._dy = np.zeros((cap, layout.ny))
        self._dz = np.zeros((cap, layout.nz))
        self._t = None if grid is not None else np.zeros(cap)
        self.grid = grid
        self.rows = 0

    def _grow(self, need):
        cap = max(need, 2 * len(self._dy))
        for name in ("_dy", "_dz", "_t"):
            old = getattr(self, name)
            if old is not None:
                new = np.zeros((cap,) + old.shape[1:])
                new[:len(old)] = old
                setattr(self, name, new)   # a reader holding the old array still sees its rows

    def sample(self, t, y, z=None):
        """One accepted point: ``y`` / ``z`` its Real and Integer/Boolean rows."""
        r = self.rows
        if r >= len(self._dy):
            self._grow(r + 1)
        self._dy[r] = y
        if z is not None and self.layout.nz:
            self._dz[r] = z[:self.layout.nz]
        if self._t is not None:
            self._t[r] = t
        self.rows = r + 1

    def samples(self, t, Y, Z):
        r, n = self.rows, len(Y)
        if r + n > len(self._dy):
            self._grow(r + n)
        self._dy[r:r + n] = Y
        if self.layout.nz:
            self._dz[r:r + n] = Z[:, :self.layout.nz]
        if self._t is not None:
            self._t[r:r + n] = t
        self.rows = r + n

    def rolled_back(self, t, step, reason):
        self.rollbacks += 1
        if self._t is not None:     # points after t are void (an algorithm that records
            while self.rows and self._t[self.rows - 1] > t:   # before it may reject)
                self.rows -= 1

    def buffers(self):
        """The preallocated ``(rows x ny)`` Real and ``(rows x nz)`` Integer/Boolean arrays
        (row r: the r-th point) that :meth:`sample` fills."""
        return self._dy, self._dz

    def completed(self):
        """Rows recorded for good, also while a stepping kernel runs in another thread (it
        counts them per step): rows below this are never written again."""
        live = self.live
        return max(self.rows, live.n_done + 1) if live is not None else self.rows

    def data(self, lo=0, hi=None):
        """(time, 2-D array rows x variables) of rows ``lo <= row < hi`` (default: every row
        recorded so far)."""
        n = self.rows if hi is None else hi
        if self.layout is None:
            return np.zeros(0), np.zeros((0, 0))
        t = self._t[lo:n].copy() if self._t is not None else \
            self.grid[0] + self.grid[1] * np.arange(lo, n)
        return t, self.layout.pick(self._dy[lo:n], self._dz[lo:n])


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
