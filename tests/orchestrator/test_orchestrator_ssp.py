"""Orchestrator: SSP/SSD/SSV reading, safe extraction and system checks (each error names the
element)."""
import re
import zipfile
from pathlib import Path

import pytest

from orch_testlib import (
    OSC_CONNECTORS,
    connector,
    fmus,  # noqa: F401 (fixture)
    oscillator_ssp,
    write_ssp,
)
from orchestrator import (
    ConnectionError_,
    FMUError,
    ParameterError,
    SSPError,
    UnsafeArchiveError,
    check_system,
    read_ssv,
    validate_ssd,
    write_ssv,
)
from orchestrator.archive import safe_extract
from orchestrator.ssd import read_ssd
from orchestrator.ssp import open_ssp

GAIN_CONNECTORS = [connector("u", "input", unit="m"), connector("y", "output", unit="m")]


def gain_system(tmp_path, fmus, connections, g_connectors=None, units=None, **kw):
    cons = g_connectors or GAIN_CONNECTORS
    return write_ssp(tmp_path / "sys", [("A", "orchtest_oscillator", OSC_CONNECTORS, ""),
                                        ("G", "orchtest_gain", cons, "")],
                     connections, fmus=fmus, units=units, **kw)


def test_oscillator_ssp_is_schema_valid_and_checks(tmp_path, fmus):
    ssp = oscillator_ssp(tmp_path / "osc", fmus)
    assert validate_ssd(tmp_path / "osc" / "SystemStructure.ssd") == []
    rep = check_system(ssp)
    assert rep["components"] == ["A", "B"]
    assert rep["parameters"]["B.k_c"] == 3.0
    # every input not driven by a connection is reported (and keeps its start value)
    assert set(rep["unconnected_inputs"]) == {"A.x_p", "A.v_p", "B.F_ext"}
    assert rep["algebraic_loops"] == []


def test_folder_and_bare_ssd_open_like_the_archive(tmp_path, fmus):
    ssp = oscillator_ssp(tmp_path / "osc", fmus)
    a = check_system(ssp)
    assert check_system(tmp_path / "osc") == a
    assert check_system(tmp_path / "osc" / "SystemStructure.ssd") == a


def test_archive_temp_dir_removed_after_close(tmp_path, fmus):
    ssp = oscillator_ssp(tmp_path / "osc", fmus)
    with open_ssp(ssp) as pkg:
        root = pkg.root
        assert (root / "SystemStructure.ssd").is_file()
    assert not root.exists()


@pytest.mark.parametrize("conn, match", [
    (("A", "x", "Nope", "u"), r"end element 'Nope' is not a component"),
    (("A", "x", "G", "nope"), r"end connector 'nope' is not declared on component 'G'"),
    (("A", "x_p", "G", "u"), r"start 'A.x_p' has causality 'input', must be output"),
    (("A", "x", "G", "y"), r"end 'G.y' has causality 'output', must be input"),
    (("A", "v", "G", "u"), r"unit mismatch 'm/s' -> 'm'"),
])
def test_bad_connections_name_the_element(tmp_path, fmus, conn, match):
    ssp = gain_system(tmp_path, fmus, [conn])
    with pytest.raises(ConnectionError_, match=match) as ei:
        check_system(ssp)
    assert "Connection 'A." in str(ei.value)


def test_type_mismatch(tmp_path, fmus):
    cons = GAIN_CONNECTORS + [connector("n_in", "input", "Integer")]
    ssp = gain_system(tmp_path, fmus, [("A", "x", "G", "n_in")], g_connectors=cons)
    with pytest.raises(ConnectionError_, match=r"type mismatch: Real -> Integer"):
        check_system(ssp)


def test_connector_declaration_must_match_fmu(tmp_path, fmus):
    cons = [connector("u", "output", unit="m"), connector("y", "output", unit="m")]
    ssp = gain_system(tmp_path, fmus, [], g_connectors=cons)
    with pytest.raises(ConnectionError_, match=r"kind 'output' differs.*Connector 'G.u'"):
        check_system(ssp)


def test_two_sources_to_one_input(tmp_path, fmus):
    ssp = gain_system(tmp_path, fmus, [("A", "x", "G", "u"), ("A", "F_c", "G", "u")],
                      units=None)
    with pytest.raises(ConnectionError_, match=r"'G.u' is driven by two sources: 'A.x' and "
                                               r"'A.F_c'"):
        check_system(ssp)


def test_unit_conversion_from_ssd_units(tmp_path, fmus):
    cons = [connector("u", "input", unit="m"), connector("y", "output", unit="m")]
    # declare the source in mm on the SSD side? The FMU says 'm': connector unit must agree,
    # so convert on the way in: A.x [m] -> G.u [m] is identity; N -> m is refused
    ssp = gain_system(tmp_path, fmus, [("A", "F_c", "G", "u")], g_connectors=cons)
    with pytest.raises(ConnectionError_, match=r"unit mismatch 'N' -> 'm'"):
        check_system(ssp)


def test_linear_transformation_and_unit_factor_fold_into_gain(tmp_path, fmus):
    from orchestrator.ssd import read_ssd
    from orchestrator.system import UnitDef, load_system, unit_conversion
    lt = '<ssc:LinearTransformation factor="2.0" offset="0.5"/>'
    ssp = gain_system(tmp_path, fmus, [("A", "F_c", "G", "u", lt)])
    with open_ssp(ssp) as pkg:
        sysm = load_system(read_ssd(pkg.ssd_path), pkg)
        (lk,) = sysm.links
        assert (lk.gain, lk.offset) == (2.0, 0.5)
    # unit conversion mm -> m and degC -> K from BaseUnit factor/offset
    reg = {"mm": UnitDef("mm", (0, 1, 0, 0, 0, 0, 0, 0), 0.001),
           "m": UnitDef("m", (0, 1, 0, 0, 0, 0, 0, 0)),
           "degC": UnitDef("degC", (0, 0, 0, 0, 1, 0, 0, 0), 1.0, 273.15),
           "K": UnitDef("K", (0, 0, 0, 0, 1, 0, 0, 0))}
    assert unit_conversion("mm", "m", reg) == (0.001, 0.0)
    assert unit_conversion("degC", "K", reg) == (1.0, 273.15)
    assert unit_conversion("m", "K", reg) is None


def test_ssd_unit_conversion_applied(tmp_path, fmus):
    """An SSD connector unit must agree with the FMU's; where the FMU declares none the SSD
    unit counts, and mm -> m is converted from the ssc:Units definitions."""
    from orchestrator.system import load_system
    cons = [connector("u", "input", unit="mm"), connector("y", "output", unit="m")]
    ssp = gain_system(tmp_path, fmus, [("A", "x", "G", "u")], g_connectors=cons,
                      units={"mm": 'm="1" factor="0.001"'})
    with pytest.raises(ConnectionError_, match=r"unit 'mm' differs from FMU variable unit 'm'"
                                               r".*Connector 'G.u'"):
        check_system(ssp)
    ssp = write_ssp(tmp_path / "b", [("F", "orchtest_fault", [connector("y", "output",
                                                                         unit="mm")], ""),
                                     ("G", "orchtest_gain", GAIN_CONNECTORS, "")],
                    [("F", "y", "G", "u")], fmus=fmus,
                    units={"mm": 'm="1" factor="0.001"', "m": 'm="1"'})
    with open_ssp(ssp) as pkg:
        (lk,) = load_system(read_ssd(pkg.ssd_path), pkg).links
        assert lk.gain == pytest.approx(0.001) and lk.offset == 0.0
    ssp = write_ssp(tmp_path / "c", [("F", "orchtest_fault", [connector("y", "output",
                                                                         unit="mm")], ""),
                                     ("G", "orchtest_gain", GAIN_CONNECTORS, "")],
                    [("F", "y", "G", "u")], fmus=fmus)
    with pytest.raises(ConnectionError_, match=r"unit mismatch 'mm' -> 'm' without a unit "
                                               r"conversion"):
        check_system(ssp)


def test_missing_fmu_resource(tmp_path, fmus):
    ssp = write_ssp(tmp_path / "s", [("X", "resources/missing.fmu", [], "")], [], fmus=fmus)
    with pytest.raises(SSPError, match=r"FMU resource 'resources/missing.fmu' of component 'X' "
                                       r"not found"):
        check_system(ssp)


def test_malformed_xml(tmp_path):
    d = tmp_path / "bad"
    d.mkdir()
    (d / "SystemStructure.ssd").write_text("<ssd:SystemStructureDescription><oops>")
    with pytest.raises(SSPError, match=r"malformed XML"):
        check_system(d)


def test_entity_expansion_rejected(tmp_path):
    d = tmp_path / "bomb"
    d.mkdir()
    (d / "SystemStructure.ssd").write_text(
        '<?xml version="1.0"?>\n<!DOCTYPE lol [<!ENTITY a "aaaaaaaaaa">'
        '<!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;">]>\n'
        '<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/'
        'SystemStructureDescription" version="1.0" name="&b;"><ssd:System name="s"/>'
        '</ssd:SystemStructureDescription>')
    with pytest.raises(SSPError, match=r"forbidden XML construct.*entities"):
        check_system(d)
    assert validate_ssd(d / "SystemStructure.ssd")  # reported as a problem, not expanded


def _zip(path, members):
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for info, data in members:
            zf.writestr(info, data)
    return path


@pytest.mark.parametrize("name, match", [("../evil.txt", r"path traversal"),
                                         ("resources/../../evil.txt", r"path traversal"),
                                         ("/etc/evil.txt", r"absolute path"),
                                         ("C:/evil.txt", r"absolute path")])
def test_zip_slip_rejected(tmp_path, name, match):
    ssp = _zip(tmp_path / "slip.ssp", [("SystemStructure.ssd", "<x/>"), (name, "pwned")])
    with pytest.raises(UnsafeArchiveError, match=match):
        check_system(ssp)
    assert not (tmp_path / "evil.txt").exists()


def test_symlink_member_rejected(tmp_path):
    info = zipfile.ZipInfo("resources/link")
    info.external_attr = (0o120777 << 16)
    ssp = _zip(tmp_path / "link.ssp", [("SystemStructure.ssd", "<x/>"), (info, "/etc/passwd")])
    with pytest.raises(UnsafeArchiveError, match=r"symlink"):
        check_system(ssp)


def test_zip_bomb_and_size_limits(tmp_path):
    ssp = _zip(tmp_path / "bomb.ssp", [("SystemStructure.ssd", "<x/>"),
                                       ("resources/zeros.bin", b"\0" * (4 * 2**20))])
    with pytest.raises(UnsafeArchiveError, match=r"compression ratio exceeds 200"):
        check_system(ssp)
    dest = tmp_path / "out"
    dest.mkdir()
    with pytest.raises(UnsafeArchiveError, match=r"zeros.bin.*> limit 1000"):
        safe_extract(ssp, dest, max_member_bytes=1000)
    with pytest.raises(UnsafeArchiveError, match=r"2 members > limit 1"):
        safe_extract(ssp, dest, max_members=1)


def test_fmu_without_an_interface_refused(tmp_path, fmus):
    """Neither co-simulation nor Model Exchange: refused by name before loading (a
    Model Exchange-only FMU is run as a Model Exchange component, tests/orchestrator/
    test_model_exchange.py)."""
    src = Path(fmus["orchtest_gain"])
    me = tmp_path / "OrchtestGain.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(me, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "modelDescription.xml":
                data = re.sub(rb"<CoSimulation[^>]*/>", b"", data)
            zout.writestr(info, data)
    ssp = write_ssp(tmp_path / "me", [("G", "orchtest_gain", [], "")], [],
                    fmus={"orchtest_gain": me})
    with pytest.raises(FMUError, match=r"neither <CoSimulation> nor <ModelExchange>") as ei:
        check_system(ssp)
    assert ei.value.component == "G"


def test_ssv_roundtrip(tmp_path):
    p = write_ssv(tmp_path / "p.ssv", {"A.m": 1.5, "A.n": 3, "A.flag": True, "A.s": "x<y",
                                       "A.L": (12.0, "mm")}, name="set")
    ps = read_ssv(p)
    assert ps.name == "set"
    assert ps.as_dict() == {"A.m": 1.5, "A.n": 3, "A.flag": True, "A.s": "x<y", "A.L": 12.0}
    assert [q.type for q in ps.parameters] == ["Real", "Integer", "Boolean", "String", "Real"]
    assert ps.parameters[-1].unit == "mm"


def test_parameter_set_by_name_or_path_and_overrides(tmp_path, fmus):
    ssp_dir = tmp_path / "osc"
    oscillator_ssp(ssp_dir, fmus)
    write_ssv(ssp_dir / "resources" / "heavy.ssv", {"A.m": 10.0})
    other = write_ssv(tmp_path / "light.ssv", {"A.m": 0.1})
    assert check_system(ssp_dir, parameter_set="heavy")["parameters"]["A.m"] == 10.0
    assert check_system(ssp_dir, parameter_set=other)["parameters"]["A.m"] == 0.1
    rep = check_system(ssp_dir, parameter_set="heavy", overrides=["A.m=2.5", "B.k=7"])
    assert rep["parameters"]["A.m"] == 2.5 and rep["parameters"]["B.k"] == 7.0
    with pytest.raises(ParameterError, match=r"parameter set 'nope' not found \(available: "
                                             r"base, heavy\)"):
        check_system(ssp_dir, parameter_set="nope")


@pytest.mark.parametrize("override, match", [
    ("A.zz=1", r"unknown variable 'zz' in component 'A'"),
    ("Q.m=1", r"unknown component 'Q'"),
    ("A.m=abc", r"value 'abc' is not a valid Real for 'A.m'"),
    ("A.x=1", r"'A.x' \(causality=output.*cannot be set"),
    ("A.m", r"not of the form Component.variable=value"),
])
def test_bad_overrides(tmp_path, fmus, override, match):
    ssp = oscillator_ssp(tmp_path / "osc", fmus)
    with pytest.raises(ParameterError, match=match):
        check_system(ssp, overrides=[override])


def test_unknown_parameter_in_ssv_names_file_and_parameter(tmp_path, fmus):
    ssp_dir = tmp_path / "osc"
    oscillator_ssp(ssp_dir, fmus, params={"B.nonsense": 1.0})
    with pytest.raises(ParameterError, match=r"unknown variable 'nonsense' in component 'B'"):
        check_system(ssp_dir)


def test_parameter_unit_conversion_from_ssv(tmp_path, fmus):
    ssp_dir = tmp_path / "osc"
    oscillator_ssp(ssp_dir, fmus)
    from orchestrator.units import UnitDef
    write_ssv(ssp_dir / "resources" / "mm.ssv", {"A.x0": (250.0, "mm")},
              units={"mm": UnitDef("mm", (0, 1, 0, 0, 0, 0, 0, 0), 0.001),
                     "m": UnitDef("m", (0, 1, 0, 0, 0, 0, 0, 0))})
    assert check_system(ssp_dir, parameter_set="mm")["parameters"]["A.x0"] == pytest.approx(0.25)
    write_ssv(ssp_dir / "resources" / "bad.ssv", {"A.x0": (1.0, "furlong")})
    with pytest.raises(ParameterError, match=r"'A.x0' is in 'furlong'.*no conversion"):
        check_system(ssp_dir, parameter_set="bad")


def test_nested_system_refused(tmp_path):
    d = tmp_path / "n"
    d.mkdir()
    (d / "SystemStructure.ssd").write_text(
        '<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/'
        'SystemStructureDescription" version="1.0" name="n"><ssd:System name="s">'
        '<ssd:Elements><ssd:System name="inner"/></ssd:Elements></ssd:System>'
        '</ssd:SystemStructureDescription>')
    with pytest.raises(SSPError, match=r"nested systems are not supported.*System 'inner'"):
        read_ssd(d / "SystemStructure.ssd")
