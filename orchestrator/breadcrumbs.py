"""Breadcrumbs: where a run is, in memory that outlives the process.

A run keeps one small memory-mapped record of what it is doing: the phase (loading,
instantiating, initialising, stepping, freeing), the component and FMI call when known, and
the simulation time. The step kernel writes its own progress into the same record on every
FMI call (the operation about to run and the steps completed), so the record names the call
in which an FMU segfaulted, aborted, exited or hung, at no measurable cost.

Without a file the record lives in anonymous memory: the run's supervisor reads it to say
which call did not return (:mod:`orchestrator.supervisor`). With a file
(``simulate(..., breadcrumbs=PATH)``) the pages belong to the file, so after the process died
:func:`read` (another process) still finds the last words; a study worker uses this to name
the cause of a crashed run.

Layout (little-endian, ``SIZE`` bytes): ``MAGIC``; the kernel's result record (``n_done``,
``code``, ``err``, ``status``: four int64, :class:`orchestrator.step_kernel._Result`); whether
the kernel is the one stepping (int64), its t0 and h (double); then two length-prefixed JSON
texts: the Python side's breadcrumb and the kernel's operation table (err -> component, call,
time offset).
"""

import ctypes
import json
import mmap
import os
import struct

SIZE = 1 << 16
MAGIC = b"ORCBRD1\0"
_RESULT = 8                   # offset of the kernel's result record (4 x int64)
_KERNEL = 40                  # int64 kernel active, double t0, double h
_CRUMB, _CRUMB_MAX = 64, 4032
_TABLE = 4096


class Breadcrumbs:
    """The run's record; ``path`` None: anonymous memory (this process only)."""

    def __init__(self, path=None):
        self.path = None if path is None else os.fspath(path)
        if self.path is None:
            self._mm = mmap.mmap(-1, SIZE)
        else:
            with open(self.path, "wb+") as f:
                f.truncate(SIZE)
                self._mm = mmap.mmap(f.fileno(), SIZE)
        self._mm[:8] = MAGIC
        self._views = []
        self.components = []
        self._table = []
        self.mark("starting")

    def mark(self, phase, component=None, call=None, time=None):
        """Record the phase now entered (the kernel's record no longer applies)."""
        self.phase = phase
        text = json.dumps({"phase": phase, "component": component, "call": call,
                           "time": time}).encode()[:_CRUMB_MAX]
        mm = self._mm
        mm[_KERNEL:_KERNEL + 8] = struct.pack("<q", 0)
        mm[_CRUMB + 4:_CRUMB + 4 + len(text)] = text
        mm[_CRUMB:_CRUMB + 4] = struct.pack("<i", len(text))

    def call(self, component, call, time=None):
        """An FMI call about to be made in the current phase."""
        self.mark(self.phase, component, call, time)

    def kernel(self, result_type, components, table, t0, h):
        """A ``result_type`` (ctypes Structure) in the record for the step kernel to fill,
        with its operation table ``table[err] = (component index, call, time offset)`` or
        None; marks the phase 'stepping'."""
        self.mark("stepping")
        self.components, self._table = list(components), list(table)
        text = json.dumps({"components": self.components, "table": self._table}).encode()
        if len(text) + _TABLE + 4 > SIZE:    # a huge system: name the phase only
            text = b"{}"
        mm = self._mm
        mm[_TABLE + 4:_TABLE + 4 + len(text)] = text
        mm[_TABLE:_TABLE + 4] = struct.pack("<i", len(text))
        res = result_type.from_buffer(mm, _RESULT)
        ctypes.memset(ctypes.addressof(res), 0, ctypes.sizeof(res))
        self._views.append(res)
        mm[_KERNEL:_KERNEL + 24] = struct.pack("<qdd", 1, t0, h)
        return res

    def where(self):
        """``{phase, component, call, time}`` now (see :func:`read`)."""
        return _decode(self._mm)

    def close(self):
        self._views.clear()
        try:
            self._mm.close()
        except BufferError:     # a kernel record still referenced: freed with it
            pass


def read(path):
    """The last breadcrumb in the file ``path`` (None if it is missing or not one)."""
    try:
        with open(path, "rb") as f:
            data = f.read(SIZE)
    except OSError:
        return None
    if len(data) < SIZE or data[:8] != MAGIC:
        return None
    return _decode(data)


def _json(buf, off):
    (n,) = struct.unpack_from("<i", buf, off)
    if not 0 < n <= SIZE - off - 4:
        return {}
    try:
        return json.loads(bytes(buf[off + 4:off + 4 + n]))
    except ValueError:
        return {}


def _decode(buf):
    crumb = _json(buf, _CRUMB)
    out = {"phase": crumb.get("phase"), "component": crumb.get("component"),
           "call": crumb.get("call"), "time": crumb.get("time")}
    active, t0, h = struct.unpack_from("<qdd", buf, _KERNEL)
    if active:
        n_done, _code, err, _status = struct.unpack_from("<4q", buf, _RESULT)
        info = _json(buf, _TABLE)
        table, comps = info.get("table") or [], info.get("components") or []
        out["time"] = t0 + n_done * h
        if 0 <= err < len(table) and table[err]:
            ci, call, dt = table[err]
            out["component"] = comps[ci] if 0 <= ci < len(comps) else None
            out["call"] = call
            out["time"] += dt or 0.0
    return out


def describe(where):
    """``where`` as words: "in fmi2DoStep of component 'F' at t=0.5 (stepping)"."""
    if not where or not where.get("phase"):
        return "at an unknown point of the run"
    parts = []
    if where.get("call"):
        parts.append(f"in {where['call']}")
    if where.get("component"):
        parts.append(f"of component '{where['component']}'" if where.get("call")
                     else f"in component '{where['component']}'")
    if where.get("time") is not None:
        parts.append(f"at t={where['time']:.6g}")
    head = " ".join(parts)
    return f"{head} ({where['phase']})" if head else f"while {where['phase']}"
