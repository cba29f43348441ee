"""What one run can keep on disk for the next: checked model descriptions, schema verdicts and
extracted archives, keyed by the SHA-256 of the file they were made from.

A single ``python -m orchestrator run`` spends a good share of its setup on work whose result
depends only on the bytes of its input files: parsing and checking each modelDescription.xml,
validating the SSD and SSV files against the SSP schema, extracting the SSP and every FMU.
This module keeps those results in the per-user cache folder the compiled kernels live in
(:func:`cache_dir`), so that a second run of the same SSP skips them.

Rules that keep a cached run identical to an uncached one:

* a key is the SHA-256 of the input file's bytes together with :func:`code_key` of the
  modules whose code produced the result (and the versions of the libraries involved), so a
  changed file or a changed checker is never answered from the cache;
* only successes are stored (a run with a broken file redoes the work and reports the error
  exactly as without the cache);
* an extracted folder (:class:`SharedExtractionCache`) is leased to one user at a time across
  processes (an exclusive ``flock`` on its lock file), and reused only if every file is as
  extracted (size and mtime, as :class:`~orchestrator.cache.ExtractionCache` checks); else it
  is extracted anew, with the archive checks of :func:`~orchestrator.archive.safe_extract`;
* the cache folder must belong to the user and not be writable by others, otherwise nothing
  is read from it (a pickle from a folder someone else can write is never loaded).

``ORCHESTRATOR_CACHE=off`` disables the cache (the kernels are still cached);
``ORCHESTRATOR_CACHE_DIR`` moves it. Deleting the folder at any time is safe between runs.
"""

import hashlib
import json
import os
import pickle
import shutil
import stat
import sys
import tempfile
from pathlib import Path

from .archive import safe_extract
from .cache import _snapshot
from .errors import OrchestratorError

try:
    import fcntl
except ImportError:        # Windows: no shared extraction cache
    fcntl = None

__all__ = ["cache_dir", "enabled", "code_key", "load", "store", "SharedExtractionCache",
           "process_cache"]

ENV = "ORCHESTRATOR_CACHE"
_HERE = Path(__file__).parent
_CODE_KEYS = {}
_ROOT_OK = {}
_PROCESS = {}


def cache_dir():
    """The per-user cache folder: ``$ORCHESTRATOR_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/orchestrator``, else ``~/.cache/orchestrator``."""
    env = os.environ.get("ORCHESTRATOR_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "orchestrator"


def enabled():
    """Whether results may be read from and written to the cache."""
    if os.environ.get(ENV, "on").strip().lower() in ("off", "0", "no", "false"):
        return False
    return _root() is not None


def _root():
    """The cache folder if it is (or can be made) ours and private enough, else None."""
    root = cache_dir()
    key = str(root)
    if key not in _ROOT_OK:
        _ROOT_OK[key] = None
        try:
            root.mkdir(parents=True, exist_ok=True, mode=0o700)
            st = root.stat()
            if (sys.platform == "win32" or st.st_uid == os.getuid()) \
                    and not st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
                _ROOT_OK[key] = root
        except OSError:
            pass
    return _ROOT_OK[key]


def code_key(*modules, extra=()):
    """Hex digest of the source of ``modules`` (file names in this package) and ``extra``
    strings (library versions): part of every key, so a changed checker misses the cache."""
    k = (modules, tuple(extra))
    if k not in _CODE_KEYS:
        h = hashlib.sha256(repr((sys.version_info[:2], tuple(extra))).encode())
        for m in modules:
            h.update((_HERE / m).read_bytes())
        _CODE_KEYS[k] = h.hexdigest()[:16]
    return _CODE_KEYS[k]


def _entry(kind, key):
    root = _root()
    return None if root is None else root / kind / f"{key}.pickle"


def load(kind, key):
    """The object stored under ``kind``/``key``, or None (absent, disabled or unreadable)."""
    if not enabled():
        return None
    path = _entry(kind, key)
    try:
        with open(path, "rb") as f:
            return pickle.load(f)
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ImportError,
            TypeError, ValueError):
        return None


def store(kind, key, obj):
    """Store ``obj`` under ``kind``/``key`` (atomically; a failure to write is ignored: the
    cache is an optimisation, never a reason for a run to fail)."""
    if not enabled():
        return
    path = _entry(kind, key)
    try:
        path.parent.mkdir(mode=0o700, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=path.stem[:16], suffix=".tmp", dir=path.parent)
        try:
            with os.fdopen(fd, "wb") as f:
                pickle.dump(obj, f, protocol=pickle.HIGHEST_PROTOCOL)
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
    except (OSError, pickle.PicklingError, TypeError, AttributeError):
        pass


class SharedExtractionCache:
    """Leases of extracted archives (.ssp, .fmu) kept in the cache folder across processes:
    the interface of :class:`~orchestrator.cache.ExtractionCache` (``acquire`` / ``release``
    / ``close``), folders ``extract/<sha256[:32]>-<n>`` each with its lock file and the
    snapshot of its files as extracted.

    Attributes
    ----------
    extractions, reuses : int
        How many leases of this object needed an extraction and how many reused a folder.
    """

    MAX_COPIES = 64
    MAX_FOLDERS = 256

    def __init__(self, root=None):
        base = Path(root) if root is not None else _root()
        if base is None or fcntl is None:
            raise OrchestratorError("cache folder is not usable", file=cache_dir())
        self.root = base / "extract"
        self.root.mkdir(mode=0o700, parents=True, exist_ok=True)
        self._leased = {}          # folder -> open lock file
        self.extractions = 0
        self.reuses = 0
        self.closed = False

    def acquire(self, archive, sha256, display=None, **limits):
        """A folder holding the extracted ``archive`` (SHA-256 ``sha256``), leased until
        :meth:`release`.

        Raises
        ------
        UnsafeArchiveError, SSPError
            As :func:`~orchestrator.archive.safe_extract` (nothing is kept then).
        """
        if self.closed:
            raise OrchestratorError("extraction cache is closed", file=self.root)
        self.root.mkdir(mode=0o700, parents=True, exist_ok=True)   # deleted since: anew
        for n in range(self.MAX_COPIES):
            folder = self.root / f"{sha256[:32]}-{n}"
            lock = open(f"{folder}.lock", "a+b")
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
                if os.fstat(lock.fileno()).st_ino != os.stat(f"{folder}.lock").st_ino:
                    raise OSError("lock file pruned meanwhile")
            except OSError:
                lock.close()
                continue                      # leased by another run: the next copy
            try:
                if self._intact(folder):
                    self.reuses += 1
                else:
                    self._extract(archive, folder, display, limits)
                    self.extractions += 1
                    self._prune()
            except BaseException:
                lock.close()
                raise
            os.utime(lock.fileno())           # last use, for pruning
            self._leased[folder] = lock
            return folder
        raise OrchestratorError(f"more than {self.MAX_COPIES} leases of one archive",
                                file=display or archive)

    @staticmethod
    def _snap_path(folder):
        return Path(f"{folder}.files.json")

    def _intact(self, folder):
        try:
            snap = json.loads(self._snap_path(folder).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return False
        return folder.is_dir() and {k: tuple(v) for k, v in snap.items()} == _snapshot(folder)

    def _extract(self, archive, folder, display, limits):
        self._snap_path(folder).unlink(missing_ok=True)
        shutil.rmtree(folder, ignore_errors=True)
        folder.mkdir(mode=0o700)
        try:
            safe_extract(archive, folder, display=display, **limits)
        except BaseException:
            shutil.rmtree(folder, ignore_errors=True)
            raise
        tmp = self._snap_path(folder).with_suffix(".tmp")
        tmp.write_text(json.dumps(_snapshot(folder)), encoding="utf-8")
        os.replace(tmp, self._snap_path(folder))

    def _prune(self):
        """Delete the least recently used folders beyond :attr:`MAX_FOLDERS` (those not
        leased), so that the cache of many rebuilt FMUs does not grow without bound."""
        aged = []
        for path in self.root.glob("*.lock"):
            try:                              # another process may prune it meanwhile
                aged.append((path.stat().st_mtime_ns, path))
            except OSError:
                continue
        aged.sort()
        for _, path in aged[:max(0, len(aged) - self.MAX_FOLDERS)]:
            try:
                with open(path, "a+b") as lock:
                    fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    folder = Path(str(path)[:-len(".lock")])
                    self._snap_path(folder).unlink(missing_ok=True)
                    shutil.rmtree(folder, ignore_errors=True)
                    path.unlink(missing_ok=True)
            except OSError:
                continue                      # leased, or gone already

    def release(self, folder, reuse=True):
        """Give a leased folder back: kept for the next run only if ``reuse`` and its files
        are exactly as extracted, else deleted."""
        folder = Path(folder)
        lock = self._leased.pop(folder, None)
        if lock is None:
            raise OrchestratorError("folder is not leased from this cache", file=folder)
        try:
            if not (reuse and self._intact(folder)):
                self._snap_path(folder).unlink(missing_ok=True)
                shutil.rmtree(folder, ignore_errors=True)
        finally:
            lock.close()                      # closing the file drops the flock

    def close(self):
        """End the leases still held (their folders are checked again by the next user)."""
        self.closed = True
        for lock in self._leased.values():
            lock.close()
        self._leased.clear()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __repr__(self):
        return (f"SharedExtractionCache({str(self.root)!r}, extractions={self.extractions}, "
                f"reuses={self.reuses})")


def process_cache():
    """The :class:`SharedExtractionCache` of this process (one per cache folder), or None when
    the cache is disabled or unusable: what a run leases its folders from when the caller
    gives no cache. It holds no lease between runs; the locks of a run left in an FMU call
    end with the process."""
    if not enabled() or fcntl is None:
        return None
    key = str(cache_dir())
    if key not in _PROCESS:
        try:
            _PROCESS[key] = SharedExtractionCache()
        except (OSError, OrchestratorError):
            return None
    return _PROCESS[key]
