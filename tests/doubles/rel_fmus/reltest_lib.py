"""Helpers of the reliability tests: the fault-injection C FMU, FMU/SSP patching, CLI capture.

Fixtures (import them into a test module: ``from reltest_lib import rel_fault_fmu``):

* ``rel_fault_fmu``: ``tests/doubles/rel_fmus/reltest_fault`` compiled with gcc (FMI 2.0 CS,
  linux64) by the C test-double builder of ``tests/doubles/c_fmus/build.py``;
* ``rel_newt_ssp``: the Newt SSP packed from the session's ``built_fmus``;
* ``private_tmp``: ``tempfile.tempdir`` pointed at an empty folder for the test, so a test
  can prove that every temporary extraction folder was removed.
"""
import io
import re
import tempfile
import zipfile
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest

from orch_testlib import OSC_CONNECTORS, binding, connector, write_ssp

HERE = Path(__file__).resolve().parent

FAULT_CONNECTORS = [connector("u", "input", unit="m"), connector("y", "output", unit="m")]
MODES = {"none": 0, "discard": 1, "error": 2, "fatal": 3, "nan": 4, "inf": 5, "init_error": 6,
         "init_logged": 7, "get_error": 8}


@pytest.fixture(scope="session")
def rel_fault_fmu(tmp_path_factory):
    from c_fmus.build import build_c_fmu
    from shared_build import shared_build
    return shared_build(tmp_path_factory, "rel_fmus",
                        lambda out: build_c_fmu(HERE / "reltest_fault", out))


@pytest.fixture(scope="session")
def rel_newt_ssp(built_fmus, tmp_path_factory):
    from newt_cosim.ssp import pack as ssp_pack
    out = tmp_path_factory.mktemp("rel_newt") / "NewtFrontSuspension.ssp"
    return ssp_pack.pack_ssp(built_fmus, out)


@pytest.fixture
def private_tmp(tmp_path, monkeypatch):
    d = tmp_path / "private_tmp"
    d.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(d))
    return d


def fault_system(folder, fault_fmu, osc_fmu, mode="none", fail_time=0.5, sleep=0.0,
                 archive=True):
    """A (orchtest oscillator) -> F (reltest_fault): F.u = A.x. Parameters in an .ssv."""
    from orchestrator.ssv import write_ssv
    folder = Path(folder)
    (folder / "resources").mkdir(parents=True, exist_ok=True)
    write_ssv(folder / "resources" / "p.ssv",
              {"F.mode": MODES[mode], "F.fail_time": fail_time, "F.sleep": sleep, "A.x0": 1.0,
               "A.k": 1.0, "A.m": 1.0})
    components = [("A", "osc", OSC_CONNECTORS, ""), ("F", "fault", FAULT_CONNECTORS, "")]
    return write_ssp(folder, components,
                     [("A", "x", "F", "u")], fmus={"osc": osc_fmu, "fault": fault_fmu},
                     bindings=binding("resources/p.ssv"), archive=archive)


def patch_zip(src, dst, transform=None, drop=(), add=()):
    """Copy a zip (FMU/SSP) member by member.

    transform(name, data) -> data (or None to keep); drop: names or regexes to leave out;
    add: (ZipInfo or name, data) members appended.
    """
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            if any(info.filename == d or re.fullmatch(d, info.filename) for d in drop):
                continue
            data = zin.read(info)
            if transform is not None:
                new = transform(info.filename, data)
                data = data if new is None else new
            zout.writestr(info, data)
        for info, data in add:
            zout.writestr(info, data)
    return Path(dst)


def zip_folder(folder, out):
    """Zip an SSP folder (paths relative to it)."""
    folder = Path(folder)
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zf:
        for p in sorted(folder.rglob("*")):
            if p.is_file():
                zf.write(p, p.relative_to(folder).as_posix())
    return Path(out)


def run_cli(main, argv):
    """Call a CLI ``main(argv)`` in-process: (exit code, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:          # argparse usage errors
            code = exc.code
    return code, out.getvalue(), err.getvalue()
