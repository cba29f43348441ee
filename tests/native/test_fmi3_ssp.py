"""The SSPs over the FMI 3.0 twins (``NewtFrontSuspension-fmi3.ssp``, ``NewtHalfVehicle-fmi3.ssp``,
packed by ``newt_cosim.ssp.pack.pack_all`` as ``python build_fmus.py`` does): the same SSD and
parameter files as the FMI 2.0 native SSPs, the FMI 3.0 twins as the components; and our master
on them, bit for bit equal to the FMI 2.0 native SSPs - skipped, naming the master's refusal,
while the master takes FMI 2.0 only. NewtWithGyro over the FMI 3.0 twins too (packed here; the
build ships no FMI 3.0 gyro SSP), so that every FMI 3.0 twin, the GyroStabilizer's included,
runs in our master."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest
from fmpy import read_model_description

STOP, H = 2.0, 1e-3


@pytest.fixture(scope="module")
def ssps(native_fmus, native_fmi3_fmus, built_fmus, tmp_path_factory) -> dict:
    from newt_cosim.ssp import half as ssp_half
    from newt_cosim.ssp import pack as ssp_pack

    build = tmp_path_factory.mktemp("fmi3_ssp")
    archives = ssp_pack.pack_all(built_fmus, build, native_paths=native_fmus,
                                 fmi3_paths=native_fmi3_fmus)
    wanted = {"front": (ssp_pack.native_ssp(build), ssp_pack.fmi3_ssp(build)),
              "half": (ssp_half.native_ssp(build), ssp_half.fmi3_ssp(build))}
    for native, fmi3 in wanted.values():
        assert native in archives and fmi3 in archives, (archives, native, fmi3)
    gyro = ssp_pack.native_variant_ssp(build)
    assert gyro in archives, archives
    wanted["gyro"] = (gyro, ssp_pack.pack_variant_ssp(native_fmi3_fmus,
                                                      build / "NewtWithGyro-fmi3.ssp"))
    return wanted


def test_fmi3_ssps_hold_the_same_system_over_the_fmi3_twins(ssps, tmp_path):
    for what, (native, fmi3) in ssps.items():
        with zipfile.ZipFile(native) as a, zipfile.ZipFile(fmi3) as b:
            names = set(a.namelist())
            assert names == set(b.namelist()), what
            for name in names:
                if name.endswith(".fmu"):
                    md2 = read_model_description(a.extract(name, tmp_path / what / "2"))
                    md3 = read_model_description(b.extract(name, tmp_path / what / "3"))
                    assert (md2.fmiVersion, md3.fmiVersion) == ("2.0", "3.0"), (what, name)
                    assert md3.guid == md2.guid, (what, name)
                else:  # SSD and parameter sets: the same files
                    assert a.read(name) == b.read(name), (what, name)


def _run(ssp):
    from orchestrator import simulate

    return simulate(ssp, stop_time=STOP, step=H, algorithm="jacobi", extrapolation=0,
                    progress=False)


@pytest.mark.parametrize("what", ["front", "half", "gyro"])
def test_our_master_runs_the_fmi3_ssp_as_the_fmi2_native_ssp_bit_for_bit(ssps, what):
    """The first STOP s (the gyro's test gust at 1.0-1.2 s among them), every signal equal."""
    from orchestrator.errors import FMUError

    native, fmi3 = ssps[what]
    try:
        theirs = _run(fmi3)
    except FMUError as exc:
        if "FMI version '3.0' is not supported" in str(exc):
            pytest.skip(f"the master takes FMI 2.0 FMUs only; this runs once it takes FMI 3.0 "
                        f"co-simulation: {exc}")
        raise
    ours = _run(native)
    assert list(theirs.names) == list(ours.names)
    if what == "gyro":  # the gust rolls the vehicle: the gyro's signals are not trivially equal
        assert np.ptp(np.asarray(ours["GyroStabilizer.phi"])) > 1e-3
    for name in ours.names:
        assert np.array_equal(np.asarray(theirs[name]), np.asarray(ours[name])), (what, name)
