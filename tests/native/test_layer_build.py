"""The native FMUs as packed by build_native: valid, complete, self-contained."""

from __future__ import annotations

import re
import shutil
import subprocess
import zipfile

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

import build_native


def test_every_native_fmu_validates_without_a_message(native_fmus):
    assert native_fmus
    for name, path in native_fmus.items():
        assert validate_fmu(str(path)) == [], name


def test_guid_is_native_and_differs_from_the_python_twin(native_fmus, python_fmus):
    for name, path in native_fmus.items():
        md = read_model_description(str(path))
        assert md.guid != read_model_description(str(python_fmus[name])).guid
        assert md.coSimulation.needsExecutionTool is False
        assert md.coSimulation.canHandleVariableCommunicationStepSize is True
        assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate


def test_same_interface_as_the_python_twin(native_fmus, python_fmus):
    """The same variables and input dependencies; the native twin's Model Exchange interface
    adds only its continuous states (knowns of an output there) to the dependencies."""
    def interface(path):
        md = read_model_description(str(path))
        states = {d.variable.derivative.name for d in md.derivatives}
        return [(v.name, v.valueReference, v.type, v.causality, v.variability, v.initial,
                 v.start, v.unit, v.min, v.max, v.description) for v in md.modelVariables], \
            [(u.variable.name, [d.name for d in u.dependencies if d.name not in states])
             for u in md.outputs], \
            (md.defaultExperiment.stopTime, md.defaultExperiment.stepSize), \
            [(u.variable.name, sorted(d.name for d in u.dependencies if d.name in states))
             for u in md.outputs], states

    for name, path in native_fmus.items():
        native, python = interface(path), interface(python_fmus[name])
        assert native[:3] == python[:3], name
        assert python[3:] == ([(n, []) for n, _ in python[3]], set()), name
        for output, deps in native[3]:  # a state depends on itself, any other output on all
            assert deps == ([output] if output in native[4] else sorted(native[4])), name


def test_sources_and_binaries_are_complete(native_fmus):
    for name, path in native_fmus.items():
        with zipfile.ZipFile(path) as zf:
            files = set(zf.namelist())
        md = read_model_description(str(path))
        listed = md.buildConfigurations[0].sourceFileSets[0].sourceFiles
        assert listed and all(f"sources/{f}" in files for f in listed)
        assert "sources/model_interface.h" in files and "sources/newt_model.h" in files
        assert f"binaries/linux64/{name}.so" in files
        if shutil.which(build_native.MINGW):
            assert f"binaries/win64/{name}.dll" in files


def test_log_categories_match_the_layer(native_fmus):
    text = (build_native.FMI_DIR / "newt_instance.c").read_text()
    body = re.search(r"CATEGORIES\[\w*\] = \{(.*?)\};", text, re.S).group(1)
    assert re.findall(r'"(\w+)"', body) == list(build_native.LOG_CATEGORIES)
    for path in native_fmus.values():
        md = read_model_description(str(path))
        assert [c.name for c in md.logCategories] == list(build_native.LOG_CATEGORIES)


@pytest.mark.skipif(shutil.which("x86_64-w64-mingw32-objdump") is None,
                    reason="x86_64-w64-mingw32-objdump (binutils-mingw-w64) not installed")
def test_win64_dlls_import_only_the_system_runtime(native_fmus, tmp_path):
    for name, path in native_fmus.items():
        with zipfile.ZipFile(path) as zf:
            dll = zf.extract(f"binaries/win64/{name}.dll", tmp_path)
        out = subprocess.run(["x86_64-w64-mingw32-objdump", "-p", dll], capture_output=True,
                             text=True, check=True).stdout
        dlls = {d.lower() for d in re.findall(r"DLL Name: (\S+)", out)}
        assert dlls <= {"kernel32.dll", "msvcrt.dll"}, (name, dlls)
        exported = set(re.findall(r"\]\s+(fmi2\w+)", out))
        assert "fmi2DoStep" in exported and "fmi2Instantiate" in exported


def test_missing_cross_compiler_is_a_clear_error(monkeypatch, tmp_path):
    monkeypatch.setattr(build_native, "MINGW", "x86_64-no-such-compiler-gcc")
    with pytest.raises(build_native.BuildError, match="--skip-win64"):
        build_native.build_all(tmp_path, only=["TorqueProfile"])


def test_unchanged_sources_are_up_to_date_and_keep_the_guid(tmp_path):
    first = build_native.build_all(tmp_path, only=["TorqueProfile"], skip_win64=True)
    path = first["TorqueProfile"]
    stamp = path.stat().st_mtime_ns
    guid = read_model_description(str(path)).guid
    again = build_native.build_all(tmp_path, only=["TorqueProfile"], skip_win64=True)
    assert again == first and path.stat().st_mtime_ns == stamp
    forced = build_native.build_all(tmp_path, only=["TorqueProfile"], skip_win64=True, force=True)
    assert read_model_description(str(forced["TorqueProfile"])).guid == guid


def test_the_generated_header_follows_the_declaration():
    import build_fmus

    cls = build_fmus.dev_class("TorqueProfile")
    header = build_native.interface_header(cls, "{guid}")
    assert "#define MODEL_IDENTIFIER TorqueProfile" in header
    assert '#define MODEL_GUID "{guid}"' in header and "#define NVARS 5" in header
    for vr, v in enumerate(cls.VARIABLES):
        assert f"#define VR_{v.name} {vr}\n" in header
    assert ('{"table_file", NEWT_STRING, NEWT_PARAMETER, "", 0.0, "thesis_manoeuvre.csv", '
            '0, 0.0, 0, 0.0}') in header
    # declared min = POSITIVE (DBL_MIN: "> 0"), exactly as repr writes it
    assert ('{"time_scale", NEWT_REAL, NEWT_PARAMETER, "1", 1.0, NULL, 1, 2.2250738585072014e-308, '
            '0, 0.0}') in header
