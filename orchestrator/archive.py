"""Safe reading of untrusted zip archives (``.ssp`` and ``.fmu``): the one policy.

Every member is checked before anything is read or extracted (:func:`check_members`): no
``..``, no absolute or drive path, no backslash, no duplicate name, no symlink or other special
file, and the size and compression-ratio limits below. The byte count is enforced again while
reading (:func:`read_member`) or extracting (:func:`safe_extract`), so a lying zip header cannot
inflate past the limits. The same limits and checks serve the master (:mod:`orchestrator.ssp`,
:mod:`orchestrator.system`, :mod:`orchestrator.fmu_instance`, :mod:`orchestrator.cache`) and
applications that inspect an FMU without running it (``newt-cosim check-slot``).

Member names are used as they are, never rewritten: a backslash is refused rather than read as a
separator. The zip format's separator is ``/`` (APPNOTE 4.4.17); a name with ``\\`` is either
a Windows tool's bug or an attempt to make the checked view differ from the extracted one
(``a\\b`` and ``a/b`` would be two members landing on one file). The same holds for duplicate
names, where unzip tools differ in which copy they keep.
"""

import hashlib
import os
import stat
import time
import zipfile
import zlib
from pathlib import Path, PurePosixPath

from .errors import SSPError, UnsafeArchiveError

# Archive limits (stated, overridable per call): an SSP with FMUs is typically a few MB.
MAX_MEMBERS = 10_000
MAX_MEMBER_BYTES = 512 * 2**20        # one uncompressed member
MAX_TOTAL_BYTES = 2 * 2**30           # whole archive, uncompressed
MAX_RATIO = 200                       # uncompressed / compressed, for members > RATIO_MIN_BYTES
RATIO_MIN_BYTES = 2**20
MAX_XML_BYTES = 64 * 2**20            # one SSD / SSV / modelDescription.xml


def _check_member_name(name, archive=None):
    """Reject names that could escape the extraction directory or be read two ways."""
    if not name or "\x00" in name:
        raise UnsafeArchiveError(f"empty or NUL-containing member name {name!r}", file=archive)
    norm = name.replace("\\", "/")
    p = PurePosixPath(norm)
    if norm.startswith("/") or (len(norm) > 1 and norm[1] == ":"):
        raise UnsafeArchiveError(f"absolute path in archive member {name!r}", file=archive)
    if any(part == ".." for part in p.parts):
        raise UnsafeArchiveError(f"path traversal ('..') in archive member {name!r}",
                                 file=archive)
    # after the two checks above, so '..\x' and 'C:\x' are named for what they attempt
    if "\\" in name:
        raise UnsafeArchiveError(f"backslash in archive member {name!r} (zip member names "
                                 "use '/' as the separator)", file=archive)


def check_members(zf, archive, *, max_members=MAX_MEMBERS, max_member_bytes=MAX_MEMBER_BYTES,
                  max_total_bytes=MAX_TOTAL_BYTES, max_ratio=MAX_RATIO, dest=None):
    """Check every member of an open :class:`zipfile.ZipFile` before anything is extracted.

    Refuses names with ``..``, an absolute/drive path or a backslash, duplicate names,
    symlinks and other special files, and the size limits on the sizes the headers declare
    (the real byte count is enforced again while reading or extracting, since headers may
    lie). Returns the member list.

    Raises
    ------
    UnsafeArchiveError
    """
    infos = zf.infolist()
    if len(infos) > max_members:
        raise UnsafeArchiveError(f"archive has {len(infos)} members > limit {max_members}",
                                 file=archive)
    total = 0
    seen = set()
    for info in infos:
        _check_member_name(info.filename, archive)
        if info.filename in seen:
            raise UnsafeArchiveError(f"duplicate archive member {info.filename!r} (unzip tools "
                                     "differ in which copy they use)", file=archive,
                                     element=info.filename)
        seen.add(info.filename)
        fmt = stat.S_IFMT(info.external_attr >> 16)   # 0: no type recorded = plain file
        if fmt and fmt not in (stat.S_IFREG, stat.S_IFDIR):
            kind = "symlink" if fmt == stat.S_IFLNK else "special file"
            raise UnsafeArchiveError(f"{kind} in archive: {info.filename!r} (symlink or special "
                                     "file members are refused)", file=archive,
                                     element=info.filename)
        if info.file_size > max_member_bytes:
            raise UnsafeArchiveError(
                f"member {info.filename!r} is {info.file_size} bytes > limit "
                f"{max_member_bytes}", file=archive, element=info.filename)
        if (info.file_size > RATIO_MIN_BYTES
                and info.file_size > max_ratio * max(info.compress_size, 1)):
            raise UnsafeArchiveError(
                f"member {info.filename!r} compression ratio exceeds {max_ratio} "
                f"({info.file_size} / {info.compress_size} bytes; zip bomb?)", file=archive,
                element=info.filename)
        total += info.file_size
        if total > max_total_bytes:
            raise UnsafeArchiveError(f"archive expands to more than {max_total_bytes} bytes",
                                     file=archive)
        if dest is not None:
            target = (dest / info.filename).resolve()
            if target != dest and dest not in target.parents:
                raise UnsafeArchiveError(f"member {info.filename!r} escapes the target folder",
                                         file=archive, element=info.filename)
    return infos


def safe_extract(archive, dest, *, max_members=MAX_MEMBERS, max_member_bytes=MAX_MEMBER_BYTES,
                 max_total_bytes=MAX_TOTAL_BYTES, max_ratio=MAX_RATIO, display=None,
                 keep=None):
    """Extract a zip archive after checking every member (:func:`check_members`).

    Parameters
    ----------
    archive : path-like
        The zip file (.ssp or .fmu).
    dest : path-like
        Existing, empty target directory.
    max_members, max_member_bytes, max_total_bytes, max_ratio
        Limits; exceeding any raises :class:`UnsafeArchiveError`.
    display : str, optional
        Name of the archive in messages (default: its path).
    keep : callable(member name) -> bool, optional
        Extract only these members (all members are checked all the same).

    Raises
    ------
    UnsafeArchiveError
        Path traversal, absolute path, symlink or other special file, size/ratio limit.
    SSPError
        The file is not a readable zip archive.
    """
    archive = Path(archive)
    name = display or archive
    dest = Path(dest).resolve()
    try:
        zf = zipfile.ZipFile(archive)
    except (zipfile.BadZipFile, OSError) as exc:
        raise SSPError(f"not a readable zip archive: {exc}", file=name) from None
    with zf:
        infos = check_members(zf, name, max_members=max_members,
                              max_member_bytes=max_member_bytes,
                              max_total_bytes=max_total_bytes, max_ratio=max_ratio, dest=dest)
        written = 0
        for info in infos:
            if keep is not None and not keep(info.filename):
                continue
            target = dest / info.filename
            if info.is_dir():
                target.mkdir(parents=True, exist_ok=True)
                continue
            target.parent.mkdir(parents=True, exist_ok=True)
            n = 0
            try:
                with zf.open(info) as src, open(target, "wb") as out:
                    # count real bytes: the header sizes above may lie
                    while chunk := src.read(1 << 20):
                        n += len(chunk)
                        written += len(chunk)
                        if n > max_member_bytes or written > max_total_bytes:
                            raise UnsafeArchiveError(
                                f"member {info.filename!r} inflates beyond the size limits",
                                file=name, element=info.filename)
                        out.write(chunk)
            except (zipfile.BadZipFile, zlib.error, EOFError) as exc:
                raise SSPError(f"corrupt archive member {info.filename!r}: {exc}", file=name,
                               element=info.filename) from None


def read_member(zf, name, archive, limit=MAX_XML_BYTES):
    """The bytes of member ``name`` of an open archive whose members were checked with
    :func:`check_members`, refusing more than ``limit`` bytes (also when its header lies).

    Raises
    ------
    KeyError
        No such member (for the caller to word).
    UnsafeArchiveError
        The member is larger than ``limit``.
    SSPError
        The member is corrupt.
    """
    info = zf.getinfo(name)
    if info.file_size > limit:
        raise UnsafeArchiveError(f"member {name!r} is {info.file_size} bytes > limit {limit}",
                                 file=archive, element=name)
    try:
        with zf.open(info) as src:
            data = src.read(limit + 1)
    except (zipfile.BadZipFile, zlib.error, EOFError) as exc:
        raise SSPError(f"corrupt archive member {name!r}: {exc}", file=archive,
                       element=name) from None
    if len(data) > limit:
        raise UnsafeArchiveError(f"member {name!r} inflates beyond the size limits",
                                 file=archive, element=name)
    return data


# digests of this process's files by identity: a study opens its SSP once per run, and hashing
# a few MB of archive each time was most of what opening it cost
_DIGESTS: dict = {}
_DIGESTS_MAX = 1024
# a file changed this recently is hashed every time: file times tick coarsely (a few ms on
# Linux), so two writes inside one tick could leave the same times (git's "racy" entries)
_SETTLED_NS = 2_000_000_000


def sha256_file(path):
    """Hex SHA-256 of a file. Kept for the process while the file's device, inode, size, mtime
    and ctime are those it had when it was hashed, if its last change was over two seconds
    before: every later write or rename then moves its ctime (on POSIX; no user can set it
    back)."""
    st = os.stat(path)
    key = (os.fspath(path), st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)
    digest = _DIGESTS.get(key)
    if digest is None:
        h = hashlib.sha256()
        with open(path, "rb") as f:
            for chunk in iter(lambda: f.read(1 << 20), b""):
                h.update(chunk)
        digest = h.hexdigest()
        if max(st.st_mtime_ns, st.st_ctime_ns) < time.time_ns() - _SETTLED_NS:
            if len(_DIGESTS) >= _DIGESTS_MAX:
                _DIGESTS.clear()
            _DIGESTS[key] = digest
    return digest


def sha256_tree(folder):
    """Hex SHA-256 over the sorted relative paths and contents of all files in a folder."""
    h = hashlib.sha256()
    folder = Path(folder)
    for p in sorted(q for q in folder.rglob("*") if q.is_file()):
        h.update(p.relative_to(folder).as_posix().encode() + b"\0")
        h.update(sha256_file(p).encode())
    return h.hexdigest()
