"""Extracted SSP archives and FMUs kept between runs of one process (:class:`ExtractionCache`).

A parameter sweep runs the same SSP hundreds of times in each worker process. Without a cache
every run extracts the archive and each FMU into fresh temporary folders and removes them
afterwards: a noticeable share of a short run (docs/benchmarks.md), and disk writes that two
workers on one machine contend for. With ``simulate(..., cache=ExtractionCache())`` a run
*leases* an extracted folder and gives it back at the end; the next run of the same archive gets
it as is.

Rules that keep a cached run identical to an uncached one:

* entries are keyed by the SHA-256 of the archive (computed by the caller anyway for the
  manifest), so a rebuilt FMU or SSP is extracted anew;
* a folder is leased to one user at a time: two instances of one FMU in a run get two folders
  (and two copies of its shared library), exactly as without the cache;
* a folder is given back only if its files are unchanged and the user succeeded: size and
  mtime of every file as extracted, ``__pycache__`` aside (an FMU may write into its own
  folder). Otherwise it is deleted (``release(..., reuse=False)``, e.g. after an FMU error,
  whose library may stay loaded);
* the archive checks of :func:`~orchestrator.archive.safe_extract` run at every extraction.

The cache is not thread-safe (one per process or thread) and holds no loaded libraries: FMU
libraries are still loaded and freed per run (:class:`orchestrator.reuse.RunCache` keeps
them). :meth:`ExtractionCache.close` (or leaving its
``with`` block, or garbage collection of a cache that made its own root) deletes the folders.
"""

import itertools
import os
import shutil
import tempfile
import weakref
from pathlib import Path

from .archive import safe_extract
from .errors import OrchestratorError

__all__ = ["ExtractionCache"]


def _snapshot(folder):
    """{relative path: (size, mtime_ns)} of every file below ``folder``, except Python's
    ``__pycache__`` folders: a pythonfmu FMU's first import writes them, and Python checks a .pyc
    against its source before using it, so they cannot change what runs."""
    out = {}
    base = len(str(folder)) + 1
    for dirpath, dirs, files in os.walk(folder):
        dirs[:] = [d for d in dirs if d != "__pycache__"]
        for f in files:
            p = os.path.join(dirpath, f)
            st = os.lstat(p)
            out[p[base:]] = (st.st_size, st.st_mtime_ns)
    return out


class ExtractionCache:
    """Leases of extracted archives (.ssp, .fmu), reused across runs in one process.

    Parameters
    ----------
    root : path-like, optional
        Existing folder to extract into (default: a new private temporary folder, mode 0700).
        Deleted by :meth:`close` only if the cache created it.

    Attributes
    ----------
    extractions, reuses : int
        How many leases needed an extraction and how many reused a folder.
    """

    def __init__(self, root=None):
        if root is None:
            self.root = Path(tempfile.mkdtemp(prefix="orchestrator_cache_"))
            self._finalizer = weakref.finalize(self, shutil.rmtree, str(self.root), True)
        else:
            self.root = Path(root)
            if not self.root.is_dir():
                raise OrchestratorError("cache folder does not exist", file=self.root)
            self._finalizer = None
        self._free = {}        # sha256 -> [folder, ...] ready for reuse
        self._leased = {}      # folder -> sha256
        self._snapshots = {}   # folder -> its files right after extraction
        self._serial = itertools.count()
        self.extractions = 0
        self.reuses = 0
        self.closed = False

    def acquire(self, archive, sha256, display=None, **limits):
        """A folder holding the extracted ``archive`` (SHA-256 ``sha256``), leased to the caller
        until :meth:`release`.

        Raises
        ------
        UnsafeArchiveError, SSPError
            As :func:`~orchestrator.archive.safe_extract` (nothing is cached then).
        """
        if self.closed:
            raise OrchestratorError("extraction cache is closed", file=self.root)
        free = self._free.get(sha256)
        while free:
            folder = free.pop()
            snap = self._snapshots.get(folder)
            if folder.is_dir() and snap is not None and _snapshot(folder) == snap:
                self._leased[folder] = sha256
                self.reuses += 1
                return folder
            self._delete(folder)      # changed behind our back: never hand it out
        folder = self.root / f"{sha256[:16]}-{next(self._serial)}"
        folder.mkdir(mode=0o700)
        try:
            safe_extract(archive, folder, display=display, **limits)
        except BaseException:
            shutil.rmtree(folder, ignore_errors=True)
            raise
        self._snapshots[folder] = _snapshot(folder)
        self._leased[folder] = sha256
        self.extractions += 1
        return folder

    def release(self, folder, reuse=True):
        """Give a leased folder back; it is kept for reuse only if ``reuse`` and its files are
        exactly as extracted, else deleted."""
        folder = Path(folder)
        sha256 = self._leased.pop(folder, None)
        if sha256 is None:
            raise OrchestratorError("folder is not leased from this cache", file=folder)
        if (reuse and not self.closed and folder.is_dir()
                and _snapshot(folder) == self._snapshots.get(folder)):
            self._free.setdefault(sha256, []).append(folder)
        else:
            self._delete(folder)
        if self.closed and not self._leased and self._finalizer is not None:
            self._finalizer()

    def _delete(self, folder):
        self._snapshots.pop(folder, None)
        shutil.rmtree(folder, ignore_errors=True)

    def close(self):
        """Delete the cached folders; a folder still leased (a run in progress) is deleted when
        it is released. Leasing from a closed cache raises."""
        self.closed = True
        for folders in self._free.values():
            for f in folders:
                self._delete(f)
        self._free.clear()
        if not self._leased and self._finalizer is not None:
            self._finalizer()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __repr__(self):
        return (f"ExtractionCache({str(self.root)!r}, extractions={self.extractions}, "
                f"reuses={self.reuses})")
