"""sources/ is enough: FMPy compiles each native FMU from its sources/ (CMake, as an importer on
another platform would) and the rebuilt binary simulates like the shipped one. One FMU in the
default tier, every FMU in the long tier."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from fmpy import simulate_fmu
from layer_util import extract

pytestmark = pytest.mark.skipif(shutil.which("cmake") is None,
                                reason="cmake not installed (fmpy.build needs it)")

# the default tier rebuilds one FMU (a CMake configure and build each), the long tier all
QUICK = "TorqueProfile"


@pytest.mark.parametrize("which", ["one", pytest.param("all", marks=pytest.mark.long)])
def test_each_native_fmu_builds_from_its_sources_and_simulates(native_fmus, tmp_path, which):
    from fmpy.build import build_platform_binary

    names = [QUICK if QUICK in native_fmus else sorted(native_fmus)[0]] if which == "one" \
        else sorted(native_fmus)
    for name in names:
        path = native_fmus[name]
        shipped = extract(path, tmp_path / name / "shipped")
        rebuilt = extract(path, tmp_path / name / "rebuilt")
        so = rebuilt / "binaries" / "linux64" / f"{name}.so"
        so.unlink()
        (tmp_path / name / "cmake").mkdir()
        build_platform_binary(rebuilt, build_dir=tmp_path / name / "cmake")
        assert so.is_file(), name
        kw = dict(stop_time=2.0, step_size=1e-3, output_interval=1e-2)
        a = simulate_fmu(str(shipped), **kw)
        b = simulate_fmu(str(rebuilt), **kw)
        for out in a.dtype.names[1:]:
            if a[out].dtype.kind != "f":
                assert np.array_equal(a[out], b[out]), (name, out)
                continue
            span = np.ptp(a[out])
            assert np.all(np.abs(a[out] - b[out]) <= 1e-10 * span), (name, out)


@pytest.mark.long   # a source rebuild of every FMI 3.0 twin (the FMI 2.0 one keeps a [one] variant)
def test_each_fmi3_twin_builds_from_its_sources_and_build_description(native_fmi3_fmus,
                                                                      tmp_path):
    """FMPy compiles each FMI 3.0 twin from sources/ as its buildDescription.xml lists them;
    the rebuilt binary simulates like the shipped one (same tolerance as above)."""
    from fmpy.build import build_platform_binary

    for name, path in native_fmi3_fmus.items():
        shipped = extract(path, tmp_path / name / "shipped")
        rebuilt = extract(path, tmp_path / name / "rebuilt")
        so = rebuilt / "binaries" / "x86_64-linux" / f"{name}.so"
        so.unlink()
        (tmp_path / name / "cmake").mkdir()
        build_platform_binary(rebuilt, build_dir=tmp_path / name / "cmake")
        assert so.is_file(), name
        kw = dict(stop_time=2.0, step_size=1e-3, output_interval=1e-2)
        a = simulate_fmu(str(shipped), **kw)
        b = simulate_fmu(str(rebuilt), **kw)
        for out in a.dtype.names[1:]:
            if a[out].dtype.kind != "f":
                assert np.array_equal(a[out], b[out]), (name, out)
                continue
            span = np.ptp(a[out])
            assert np.all(np.abs(a[out] - b[out]) <= 1e-10 * span), (name, out)
