"""``newt-cosim check-slot``: slot definition, every mismatch of the wrong doubles, safe reading.

Expected mismatches are the ones each deliberately wrong modelDescription was written to contain
(see the comment at the top of each tests/doubles/c_fmus/*/modelDescription.xml).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import shutil
import zipfile
from pathlib import Path

import pytest
from defusedxml import ElementTree as DET

from c_fmus.build import C_FMU_DIR
from c_fmus.conftest_helpers import (
    c_fmus,  # noqa: F401 (fixture)
    cs_fmus,  # noqa: F401 (fixture)
    gyro_native,  # noqa: F401 (fixture)
    gyro_stand_in,  # noqa: F401 (fixture)
    me_gyro,  # noqa: F401 (fixture)
)
from fmu_helpers import lying_size
from newt_cosim.slots import check as check_slot
from newt_cosim.slots import contract as slots

ROOT = Path(__file__).resolve().parents[2]
GOOD_MD = C_FMU_DIR / "gyro_double" / "modelDescription.xml"


@pytest.fixture(scope="module")
def slot():
    return slots.load_slot("gyro")


def _cli(*argv) -> int:
    parser = argparse.ArgumentParser(prog="newt-cosim")
    sub = parser.add_subparsers(dest="command", required=True)
    check_slot.add_parser(sub)
    args = parser.parse_args(["check-slot", *map(str, argv)])
    return args.func(args)


def _mismatches(report):
    return {(f.topic, f.subject) for f in report.mismatches}


# ------------------------------------------------------------------------------- slot file
def test_slot_definition_matches_the_system_it_plugs_into(slot):
    assert slot.fmi_version == "2.0" and slot.fmi_kind == "CoSimulation"
    assert slot.base_step == 1e-3 and slot.typical_fixed_step == 5e-3
    # every source is an output connector of the Newt SSD's components (architecture.md)
    ssd = DET.parse(ROOT / "ssp" / "SystemStructure.ssd").getroot()
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription"}
    outputs = {(c.get("name"), k.get("name"))
               for c in ssd.iterfind(".//ssd:Component", ns)
               for k in c.iterfind(".//ssd:Connector", ns) if k.get("kind") == "output"}
    for c in slot.inputs:
        if c.source:
            assert tuple(c.source.split(".")) in outputs, c.source
    assert {c.name for c in slot.inputs if c.required} == {"v", "a", "y_v", "z_v"}


def test_ssd_connections_follow_a_mapping(slot):
    conns = slots.ssd_connections(slot)
    assert ("RigidLongitudinal", "v", "GyroStabilizer", "v") in conns
    assert ("QuarterCar", "z_v", "GyroStabilizer", "z_v") in conns and len(conns) == 4
    mapping = check_slot.load_mapping(C_FMU_DIR / "gyro_wrong_names" / "mapping.json")
    mapped = slots.ssd_connections(slot, "Gyro", mapping)
    assert ("RigidLongitudinal", "v", "Gyro", "Speed") in mapped


def test_malformed_slot_file_is_named(tmp_path):
    data = json.loads((slots.SLOT_DIR / "gyro.json").read_text())
    data["connectors"][0]["unit"] = "parsec"
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    with pytest.raises(slots.SlotError, match="connector 'v'.*'parsec'"):
        slots.load_slot(bad)
    with pytest.raises(slots.SlotError, match="unknown slot 'nope'"):
        slots.load_slot("nope")


# ------------------------------------------------------------------------------- candidates
def test_good_c_double_passes(c_fmus, slot, capsys):
    report = check_slot.check_candidate(c_fmus["gyro_double"], slot)
    assert report.compatible, report.format()
    assert any("multi-rate" in f.message and "5 base steps" in f.message for f in report.notes)
    # the slot recommends running a foreign FMU isolated, with its call timeout
    assert any("--isolate GyroStabilizer --call-timeout 10" in f.message
               for f in report.notes if f.topic == "isolation"), report.format()
    assert _cli(c_fmus["gyro_double"], "--slot", "gyro") == 0
    assert "RESULT: COMPATIBLE" in capsys.readouterr().out


def test_pythonfmu_stand_in_passes(gyro_stand_in, slot):
    report = check_slot.check_candidate(gyro_stand_in, slot)
    assert report.compatible, report.format()
    assert not any(f.topic == "variable" for f in report.findings)   # all 17 connectors present


def test_native_stand_in_passes(gyro_native, slot, capsys):
    """The Python-free GyroStabilizer twin: every connector, no mismatch, and the CLI says so."""
    report = check_slot.check_candidate(gyro_native, slot)
    assert report.compatible, report.format()
    assert not report.mismatches
    assert not any(f.topic == "variable" for f in report.findings)   # all 17 connectors present
    assert _cli(gyro_native, "--slot", "gyro") == 0
    assert "RESULT: COMPATIBLE" in capsys.readouterr().out


def test_wrong_names_listed_and_fixed_by_mapping(c_fmus, slot, capsys):
    report = check_slot.check_candidate(c_fmus["gyro_wrong_names"], slot)
    expected = {("variable", n) for n in ("v", "a", "y_v", "z_v", "phi", "phi_dot", "delta",
                                          "delta_dot", "M_roll")}
    assert _mismatches(report) == expected
    assert any("could be: RollTorque" in f.message for f in report.mismatches)
    mapping = C_FMU_DIR / "gyro_wrong_names" / "mapping.json"
    assert _cli(c_fmus["gyro_wrong_names"], "--mapping", mapping) == 0
    assert _cli(c_fmus["gyro_wrong_names"]) == 1
    out = capsys.readouterr().out
    for n in ("'v'", "'a'", "'y_v'", "'z_v'", "'phi'", "'phi_dot'", "'delta'", "'delta_dot'",
              "'M_roll'"):
        assert n in out                                                # every mismatch printed


def test_wrong_units_listed_with_conversion_factors(c_fmus, slot):
    report = check_slot.check_candidate(c_fmus["gyro_wrong_units"], slot)
    assert _mismatches(report) == {("unit", n) for n in ("v", "y_v", "phi", "delta_dot", "M_roll")}
    text = report.format()
    assert "0.0174532925" in text                 # deg -> rad (declared in UnitDefinitions)
    assert "0.104719755" in text                  # rpm -> rad/s (common unit, not declared)
    assert "another dimension" in text            # N is not N.m
    lenient = check_slot.check_candidate(c_fmus["gyro_wrong_units"], slot,
                                         allow_unit_conversion=True)
    assert _mismatches(lenient) == {("unit", "y_v"), ("unit", "M_roll")}


def test_wrong_causality_type_step_listed(c_fmus, slot):
    report = check_slot.check_candidate(c_fmus["gyro_wrong_causality"], slot)
    assert _mismatches(report) == {("step", ""), ("causality", "y_v"), ("causality", "phi"),
                                   ("type", "enable"), ("variability", "enable"),
                                   ("variable", "delta_dot")}
    assert any(f.subject == "wind" and f.level == "warning" for f in report.findings)
    assert any("0.0025" in f.message and "multiple" in f.message for f in report.mismatches)


def test_me_only_is_checked_as_a_model_exchange_component(c_fmus, slot):
    """A Model Exchange FMU is a kind the master runs (it integrates it): no FMI-level
    mismatch; this double is still no gyro (its variables are not the slot's)."""
    report = check_slot.check_candidate(c_fmus["me_only"], slot)
    assert not [f for f in report.mismatches if f.topic == "fmi"], report.mismatches
    assert not report.compatible
    assert any(f.topic == "variable" for f in report.mismatches)


@pytest.mark.parametrize("shape, kind", [("fmi2-cs", "fmi2-cs"), ("fmi3-cs", "fmi3-cs"),
                                         ("2.0", "fmi2-me"), ("3.0", "fmi3-me")])
def test_gyro_double_passes_in_each_shape(c_fmus, cs_fmus, me_gyro, slot, shape, kind, capsys):
    """The same gyro model as FMI 2.0 CS, FMI 3.0 CS, FMI 2.0 ME and FMI 3.0 ME FMU: every one
    fits the slot, with no mismatch, and is checked as the component kind the master runs."""
    fmu = {"fmi2-cs": c_fmus["gyro_double"], "fmi3-cs": cs_fmus["gyro_double3"]}.get(
        shape) or me_gyro[shape]
    report = check_slot.check_candidate(fmu, slot)
    assert report.compatible and not report.mismatches, report.format()
    assert not any(f.topic == "variable" for f in report.findings)   # every connector present
    assert any(f"component kind {kind}" in f.message for f in report.notes), report.format()
    # every kind the master runs can be isolated: the slot recommends it for each
    assert any("--isolate GyroStabilizer" in f.message for f in report.notes
               if f.topic == "isolation"), report.format()
    assert _cli(fmu, "--slot", "gyro") == 0
    assert "RESULT: COMPATIBLE" in capsys.readouterr().out


# ------------------------------------------------------------------------------- md variants
def _variant(tmp_path, old, new, name="modelDescription.xml") -> Path:
    text = GOOD_MD.read_text()
    assert old in text
    p = tmp_path / name
    p.write_text(text.replace(old, new))
    return p


@pytest.mark.parametrize("old, new, topic, words", [
    ('stepSize="0.005"', 'stepSize="0.02"', "step", "exceeds the slot's max_step"),
    ('  <DefaultExperiment startTime="0.0" stopTime="10.0" stepSize="0.005"/>\n', "", "step",
     "no DefaultExperiment stepSize"),
    ('fmiVersion="2.0"', 'fmiVersion="3.0"', "fmi", "fmiVersion is '3.0'"),
])
def test_model_description_variants(tmp_path, slot, old, new, topic, words):
    report = check_slot.check_candidate(_variant(tmp_path, old, new), slot)
    assert any(f.topic == topic and words in f.message for f in report.mismatches), report.format()


def test_variable_step_fmu_needs_no_fixed_step(tmp_path, slot):
    md = _variant(tmp_path, 'canHandleVariableCommunicationStepSize="false"',
                  'canHandleVariableCommunicationStepSize="true"')
    report = check_slot.check_candidate(md, slot)
    assert report.compatible and not any(f.topic == "step" and "multi-rate" in f.message
                                         for f in report.findings)


def test_unpacked_folder_without_linux_binary(tmp_path, slot):
    d = tmp_path / "fmu"
    (d / "binaries" / "win64").mkdir(parents=True)
    shutil.copy(GOOD_MD, d / "modelDescription.xml")
    (d / "binaries" / "win64" / "GyroStabilizer.dll").write_bytes(b"MZ")
    report = check_slot.check_candidate(d, slot)
    assert _mismatches(report) == {("platform", "")}
    assert "win64" in report.mismatches[0].message


def test_mapping_errors_are_mismatches(c_fmus, slot, tmp_path):
    bad = {"Speed": "v", "NoSuchVar": "a", "RollAngle": "roll"}
    report = check_slot.check_candidate(c_fmus["gyro_wrong_names"], slot, bad)
    subjects = {f.subject for f in report.mismatches if f.topic == "mapping"}
    assert subjects == {"NoSuchVar", "RollAngle"}
    junk = tmp_path / "m.json"
    junk.write_text("{not json")
    assert _cli(c_fmus["gyro_double"], "--mapping", junk) == 1


# ------------------------------------------------------------------------------- safety
def _zip(tmp_path, members: dict) -> Path:
    p = tmp_path / "cand.fmu"
    with zipfile.ZipFile(p, "w") as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return p


@pytest.mark.parametrize("member, words", [
    ("../evil.so", "path traversal ('..')"),
    ("/etc/evil", "absolute path"),
])
def test_unsafe_archive_members_refused(tmp_path, slot, member, words):
    p = _zip(tmp_path, {"modelDescription.xml": GOOD_MD.read_bytes(), member: b"x"})
    report = check_slot.check_candidate(p, slot)
    assert _mismatches(report) == {("file", "")} and words in report.mismatches[0].message


def test_entity_expansion_refused(tmp_path, slot):
    bomb = ('<?xml version="1.0"?><!DOCTYPE lolz [<!ENTITY lol "lol">'
            '<!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">]>'
            '<fmiModelDescription fmiVersion="2.0" modelName="&lol2;"/>')
    report = check_slot.check_candidate(_zip(tmp_path, {"modelDescription.xml": bomb}), slot)
    assert _mismatches(report) == {("file", "")} and "entities" in report.mismatches[0].message


@pytest.mark.parametrize("make, words", [
    (lambda d: d / "missing.fmu", "does not exist"),
    (lambda d: (d / "x.fmu").write_bytes(b"not a zip") and d / "x.fmu", "not a zip archive"),
    (lambda d: _zip(d, {"other.xml": b"<a/>"}), "no modelDescription.xml"),
    (lambda d: _zip(d, {"modelDescription.xml": b"<fmiModelDescription"}), "malformed XML"),
])
def test_unreadable_candidates_are_one_clear_mismatch(tmp_path, slot, make, words, capsys):
    path = make(tmp_path)
    report = check_slot.check_candidate(path, slot)
    assert len(report.mismatches) == 1 and words in report.mismatches[0].message
    assert _cli(path) == 1
    assert words in capsys.readouterr().out


def _symlink(name):
    info = zipfile.ZipInfo(name)
    info.external_attr = 0o120777 << 16
    return info


# one archive policy (orchestrator.archive): check-slot and the master refuse the same members
# with the same message; the limits are the master's (512 MiB a member, ratio 200 over 1 MiB)
@pytest.mark.parametrize("add, size, words", [
    pytest.param("../evil.so", None, "path traversal ('..') in archive member", id="dotdot"),
    pytest.param("binaries\\linux64\\GyroStabilizer.so", None, "backslash in archive member",
                 id="backslash"),
    pytest.param("modelDescription.xml", None, "duplicate archive member", id="duplicate"),
    pytest.param(_symlink("resources/passwd"), None, "symlink in archive", id="symlink"),
    pytest.param("resources/big.bin", 600 * 2**20, "is 629145600 bytes > limit 536870912",
                 id="oversized"),
    pytest.param("resources/zeros.bin", None, "compression ratio exceeds 200", id="zip-bomb"),
])
def test_master_and_check_slot_refuse_the_same_archive(c_fmus, slot, tmp_path, add, size, words):
    from orchestrator import UnsafeArchiveError
    from orchestrator.archive import safe_extract
    from orchestrator.system import read_fmu
    good = c_fmus["gyro_double"]
    assert read_fmu(good, "GyroStabilizer").guid           # the base FMU is accepted by both
    assert check_slot.check_candidate(good, slot).compatible
    bad = tmp_path / "cand.fmu"
    name = getattr(add, "filename", add)
    data = b"\0" * (4 * 2**20) if "zeros" in name else b"x"
    with zipfile.ZipFile(good) as zin, zipfile.ZipFile(bad, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            zout.writestr(info, zin.read(info))
        with pytest.warns(UserWarning) if name in zin.namelist() else contextlib.nullcontext():
            zout.writestr(add, data)
    if size is not None:
        lying_size(bad, name, size)
    with pytest.raises(UnsafeArchiveError) as master:
        read_fmu(bad, "GyroStabilizer")                       # what `check`/`run` do first
    assert words in master.value.message and master.value.file == str(bad)
    (tmp_path / "x").mkdir()
    with pytest.raises(UnsafeArchiveError) as extracted:
        safe_extract(bad, tmp_path / "x")                    # what loading the FMU does
    assert extracted.value.message == master.value.message
    report = check_slot.check_candidate(bad, slot)
    assert _mismatches(report) == {("file", "")}
    assert report.mismatches[0].message == f"{bad}: {master.value.message}"
    assert list((tmp_path / "x").iterdir()) == []


def test_json_output(c_fmus, capsys):
    assert _cli(c_fmus["gyro_wrong_units"], "--json") == 1
    data = json.loads(capsys.readouterr().out)
    assert data["compatible"] is False
    assert len([f for f in data["findings"] if f["level"] == "mismatch"]) == 5


# ------------------------------------------------------------------------------- FMI 3.0
def test_fmi3_cs_double_passes_the_capability_decides(cs_fmus, slot):
    """The FMI 3.0 CS twin of the good double is a drop-in: the kind of component the master
    runs decides (orchestrator.loader), not the FMI version; its fixed step and missing state
    get/set are read from FMI 3.0's attributes."""
    report = check_slot.check_candidate(cs_fmus["gyro_double3"], slot)
    assert report.compatible, report.format()
    notes = [f.message for f in report.notes]
    assert any("component kind fmi3-cs" in n for n in notes)
    assert any("fixed-step FMU (0.005 s = 5 x base step" in n for n in notes)
    assert any("no rollback" in n for n in notes)


def test_fmi3_candidate_variables_are_checked_as_ssp_types(cs_fmus, slot, tmp_path):
    """An FMI 3.0 Float32 is a Real connector, an Int8 an Integer: a roll angle exported as
    Int8 is a type mismatch, one without its binary folder x86_64-linux a platform one."""
    bad = tmp_path / "gyro3_int8.fmu"
    with zipfile.ZipFile(cs_fmus["gyro_double3"]) as zi, zipfile.ZipFile(bad, "w") as zo:
        for item in zi.infolist():
            data = zi.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'<Float64 name="phi" ', b'<Int8 name="phi" ')
            if not item.filename.startswith("binaries/"):
                zo.writestr(item, data)
    report = check_slot.check_candidate(bad, slot)
    assert _mismatches(report) == {("type", "phi"), ("platform", "")}
    assert "binaries/x86_64-linux/GyroStabilizer3.so" in report.mismatches[-1].message \
        or any("x86_64-linux" in f.message for f in report.mismatches)
