"""orchestrator.diskcache: what one run keeps on disk for the next (checked model descriptions,
schema verdicts, extracted folders), keyed by the SHA-256 of the input file.

A run answered from the cache must equal one that did all the work (results bit for bit, the
manifest apart from wall time), a changed file or a changed folder must never be answered from
it, and a broken file must give the same error with a warm cache as with none.
"""
import zipfile

import numpy as np
import pytest

from orch_testlib import (
    fmus,  # noqa: F401 (fixture)
    oscillator_reference,
    oscillator_ssp,
)
from orchestrator import SSPError, diskcache, simulate
from orchestrator.schema import check_schema


@pytest.fixture
def cache_root(tmp_path, monkeypatch):
    """A private cache folder for the model descriptions, verdicts and extracted folders (the
    compiled kernels stay in the user's)."""
    root = tmp_path / "cache"
    monkeypatch.setattr(diskcache, "cache_dir", lambda: root)
    monkeypatch.setattr(diskcache, "_PROCESS", {})
    monkeypatch.setattr(diskcache, "_ROOT_OK", {})
    monkeypatch.delenv(diskcache.ENV, raising=False)
    return root


def _run(ssp):
    return simulate(ssp, stop_time=2.0, step=0.01, algorithm="gauss-seidel", progress=False)


def _strip(manifest):
    return {k: v for k, v in manifest.items() if k != "wall_time_s"}


def test_second_run_reuses_everything_and_equals_an_uncached_run(tmp_path, fmus, cache_root,
                                                                  monkeypatch):
    ssp = oscillator_ssp(tmp_path / "osc", fmus)
    monkeypatch.setenv(diskcache.ENV, "off")
    ref = _run(ssp)
    assert not cache_root.exists()                     # off: nothing written
    exact = oscillator_reference(ref.time)             # the runs are right at all
    assert np.max(np.abs(ref["A.x"] - exact[:, 0])) < 0.05
    monkeypatch.delenv(diskcache.ENV)
    first = _run(ssp)
    cache = diskcache.process_cache()
    assert (cache.extractions, cache.reuses) == (3, 0)  # the SSP, A and B (two folders)
    mds = sorted((cache_root / "model-description").glob("*.pickle"))
    assert len(mds) == 1                               # A and B are one FMU file
    second = _run(ssp)
    assert (cache.extractions, cache.reuses) == (3, 3)
    for r in (first, second):
        assert np.array_equal(r.data, ref.data) and r.names == ref.names
        assert _strip(r.manifest) == _strip(ref.manifest)


def test_a_changed_folder_is_extracted_anew(tmp_path, fmus, cache_root):
    ssp = oscillator_ssp(tmp_path / "osc", fmus)
    ref = _run(ssp)
    cache = diskcache.process_cache()
    # an FMU folder tampered with between runs (a file of its binaries grown)
    lib = next(p for p in (cache_root / "extract").rglob("binaries/*/*") if p.is_file())
    size = lib.stat().st_size
    with open(lib, "ab") as f:
        f.write(b"\0")
    before = cache.extractions
    again = _run(ssp)
    assert cache.extractions == before + 1
    assert np.array_equal(again.data, ref.data)
    assert lib.stat().st_size == size                  # the folder is as extracted again


def test_a_rebuilt_fmu_misses_the_model_description_cache(tmp_path, fmus, cache_root):
    oscillator_ssp(tmp_path / "osc", fmus)
    folder = tmp_path / "osc"                          # the unpacked SSP, run as a folder
    _run(folder)
    fmu = next((folder / "resources").glob("*.fmu"))
    # the same FMU with one more (harmless) member: other bytes, another key
    with zipfile.ZipFile(fmu, "a") as z:
        z.writestr("documentation/extra.txt", "rebuilt")
    _run(folder)
    assert len(list((cache_root / "model-description").glob("*.pickle"))) == 2


def test_a_broken_file_gets_the_same_error_with_a_warm_cache(tmp_path, fmus, cache_root):
    oscillator_ssp(tmp_path / "osc", fmus)
    _run(tmp_path / "osc")                             # warm: the valid SSD's verdict stored
    ssd = tmp_path / "osc" / "SystemStructure.ssd"
    assert list((cache_root / "schema-valid").glob("ssd-*.pickle"))
    text = ssd.read_text(encoding="utf-8")
    bad = text.replace("<ssd:Connections>", "<ssd:Connections><ssd:Bogus/>", 1)
    assert bad != text
    ssd.write_text(bad, encoding="utf-8")
    with pytest.raises(SSPError, match="schema") as warm:
        check_schema(ssd, "ssd")
    diskcache._ROOT_OK.clear()
    with pytest.MonkeyPatch.context() as m:
        m.setenv(diskcache.ENV, "off")
        with pytest.raises(SSPError, match="schema") as cold:
            check_schema(ssd, "ssd")
    assert str(warm.value) == str(cold.value)


def test_an_unsafe_cache_folder_is_not_used(tmp_path, cache_root):
    cache_root.mkdir(mode=0o777)
    cache_root.chmod(0o777)                            # others may write: never read a pickle
    assert not diskcache.enabled()
    assert diskcache.load("model-description", "x") is None
    assert diskcache.process_cache() is None
