"""Observers: record variables into preallocated arrays and write run folders.

A run folder holds ``results.csv`` (``time`` + one column per recorded variable named
``component.variable``), ``results.mat`` (same data, Matlab-valid names, plus the original names)
and ``manifest.json`` (hashes, parameters, settings, versions, status, failure details).
"""

import functools
import json
import re
from importlib import metadata
from pathlib import Path

import numpy as np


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

    def data(self):
        """(time, 2-D array rows x variables) of the rows recorded so far."""
        n = self.rows
        out = np.empty((n, len(self.names)))
        for kind, src in (("y", self._dy), ("z", self._dz)):
            js = [j for j, (k, _) in enumerate(self._cols) if k == kind]
            if js:      # one row-wise gather per kind: far cheaper than a column at a time
                out[:, js] = src[:n, [self._cols[j][1] for j in js]]
        return self.t0 + self.h * np.arange(n), out


def write_csv(path, time, names, data):
    """``time`` + one column per name; values with 17 significant digits (round-trip exact)."""
    path = Path(path)
    table = np.column_stack([time, data]) if len(names) else time[:, None]
    header = ",".join(["time"] + list(names))
    # the bytes of np.savetxt(fmt="%.17g", delimiter=","), formatted a block of rows per
    # %-operation: savetxt's per-row call and numpy scalars add a sizeable share on top of the
    # float-to-text conversion itself, which is most of the time (docs/benchmarks.md)
    row = ",".join(["%.17g"] * table.shape[1]) + "\n"
    with open(path, "w", encoding="utf-8", newline="\n") as f:
        f.write(header + "\n")
        for i in range(0, len(table), _CSV_BLOCK):
            block = table[i:i + _CSV_BLOCK]
            f.write((row * len(block)) % tuple(block.ravel().tolist()))
    return path


_CSV_BLOCK = 1024


def matlab_names(names):
    """Map names to unique valid Matlab identifiers (letters first, [A-Za-z0-9_], <= 63)."""
    out, used = [], {"time"}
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
    from scipy.io import savemat
    mnames = matlab_names(names)
    content = {"time": np.asarray(time)}
    for j, m in enumerate(mnames):
        content[m] = data[:, j]
    content["variable_names"] = np.array(list(names), dtype=object)
    content["matlab_names"] = np.array(mnames, dtype=object)
    savemat(str(path), content, oned_as="column")
    return path


@functools.lru_cache(maxsize=1)
def _package_versions() -> tuple:
    out = {}
    for pkg in ("newt-cosim", "fmpy", "numpy", "scipy", "pythonfmu", "defusedxml"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            pass
    import platform
    out["python"] = platform.python_version()
    return tuple(out.items())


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
