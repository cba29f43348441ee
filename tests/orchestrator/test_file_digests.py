"""orchestrator.archive.sha256_file: the digest a run keys its extracted SSP, its kept system and
its FMUs by, kept per process for a file that has not changed since it was hashed (a study opens
its SSP once per run), never for one that has."""

import hashlib
import os
import time

from orchestrator import archive
from orchestrator.archive import sha256_file


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def test_a_file_changed_in_place_is_hashed_anew(tmp_path, monkeypatch):
    """A file written moments ago is hashed at every call (two writes inside one tick of the
    file clock leave the same times); once settled its digest is kept; a later rewrite of the
    same size in place, or one whose mtime is then set back, is hashed anew."""
    monkeypatch.setattr(archive, "_SETTLED_NS", 100_000_000)   # 0.1 s instead of 2 s
    monkeypatch.setattr(archive, "_DIGESTS", {})
    f = tmp_path / "system.ssp"
    f.write_bytes(b"A" * 5000)
    assert sha256_file(f) == _sha(b"A" * 5000)
    f.write_bytes(b"B" * 5000)                # same size, same inode, most likely the same tick
    assert sha256_file(f) == _sha(b"B" * 5000)
    assert archive._DIGESTS == {}             # too fresh to be kept
    time.sleep(0.3)
    assert sha256_file(f) == _sha(b"B" * 5000)
    assert list(archive._DIGESTS.values()) == [_sha(b"B" * 5000)]   # settled: kept
    assert sha256_file(f) == _sha(b"B" * 5000)
    settled = os.stat(f)
    f.write_bytes(b"C" * 5000)
    assert sha256_file(f) == _sha(b"C" * 5000)
    os.utime(f, ns=(settled.st_atime_ns, settled.st_mtime_ns))   # the old mtime put back
    assert os.stat(f).st_mtime_ns == settled.st_mtime_ns
    assert sha256_file(f) == _sha(b"C" * 5000)


def test_a_replaced_file_and_another_path_are_hashed_as_themselves(tmp_path, monkeypatch):
    """A settled digest is not the digest of another file renamed onto the same path, nor of
    another path."""
    monkeypatch.setattr(archive, "_SETTLED_NS", 0)
    monkeypatch.setattr(archive, "_DIGESTS", {})
    a, b = tmp_path / "a.fmu", tmp_path / "b.fmu"
    a.write_bytes(b"first")
    b.write_bytes(b"other")
    assert sha256_file(a) == _sha(b"first") and sha256_file(b) == _sha(b"other")
    new = tmp_path / "new.fmu"
    new.write_bytes(b"newer")
    os.replace(new, a)
    assert sha256_file(a) == _sha(b"newer")
    assert sha256_file(str(b)) == _sha(b"other")
