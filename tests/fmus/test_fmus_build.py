"""The built FMUs: validation, model description content (units, dependencies), bundling."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

import build_fmus
from child_process import run_script

NAMES = list(build_fmus.FMUS)

# Direct feedthrough per output (docs/architecture.md): which inputs each output depends on
# within a step. Everything not listed depends on no input (state/parameters only).
EXPECTED_DEPENDENCIES = {
    "QuarterCar": {"a_v": {"F_v"}, "a_u": {"y_g", "F_u"}, "F_t": {"y_g"}, "N_t": {"y_g"},
                   "contact": {"y_g"}},
    "RigidLongitudinal": {**{n: {"T_f", "T_r", "psi"} for n in
                             ("a", "N_f", "N_r", "dN", "dN_f", "F_f", "F_r", "mu_f", "mu_r")},
                          "P_f": {"T_f"}, "P_r": {"T_r"}},
    "FrontKinematics": {**{n: {"wheel_travel"} for n in
                           ("Ax", "Ay", "Bx", "By", "theta1", "theta3", "gamma", "IC_x", "IC_y",
                            "xi_F", "ADR", "wheel_shift_x", "dgamma")},
                        "dN_link": {"wheel_travel", "F_f"}, "F_u": {"wheel_travel", "F_f"},
                        "dN_spring": {"wheel_travel", "F_f", "dN_f"},
                        "F_v": {"wheel_travel", "F_f", "dN_f"}},
    "RoadProfile": {"y_g": {"x"}, "slope": {"x"}},
    "TorqueProfile": {},
    # gyro slot stand-in (ssp/gyro_slot.md): precession and yaw reaction see the pitch rate
    # z_v / b; the motor torque and what follows from it see the controller switch
    "GyroStabilizer": {"M_roll": {"z_v"}, "M_yaw": {"z_v"}, "T_gimbal": {"enable"},
                       "M_pitch": {"enable"}, "dN_f_gyro": {"enable"}, "mode": {"enable"},
                       # the Model Exchange derivatives: the torques and the pitch rate
                       **{n: {"y_v", "z_v", "M_dist", "F_lat", "enable"}
                          for n in ("phi_ddot", "delta_ddot")}},
    # half vehicle: tyre loads see the road under their wheel, the swing arm F_r
    "HalfVehicleBody": {**{n: {"y_gf"} for n in ("F_tf", "N_f", "dN_f", "contact_f")},
                        **{n: {"y_gr"} for n in ("F_tr", "N_r", "dN_r", "contact_r")},
                        "dN_link_r": {"F_r"},
                        # the Model Exchange derivatives: every force and both roads
                        **{n: {"y_gf", "y_gr", "a", "F_D", "F_r", "F_link_f"}
                           for n in ("a_s", "alpha", "a_uf", "a_ur")}},
}

# The interface of docs/architecture.md (causality per name).
ARCHITECTURE = {
    "QuarterCar": dict(
        parameter="m_v m_u k_w c_w k_t N_t0 tyre_lift_off", input="y_g F_v F_u",
        output="y_v y_u z_v z_u a_v a_u wheel_travel F_t F_w F_c N_t contact",
        calculatedParameter="RR f_n zeta omega_d r_k"),
    "RigidLongitudinal": dict(
        parameter="m g A C_D C_L C_R rho r_t x_g h_g b x_p h_p x0 v0", input="T_f T_r psi",
        output="x v a N_f N_r dN dN_f F_D F_f F_r P_f P_r mu_f mu_r",
        calculatedParameter="N_f0 N_r0"),
    "FrontKinematics": dict(
        parameter="L1 L2 L3 L4 phi y0s yA b h_g BR_front travel", input="wheel_travel F_f dN_f",
        output="Ax Ay Bx By Cx Cy theta1 theta3 gamma IC_x IC_y xi_F ADR dN_link dN_spring F_v F_u "
               "wheel_shift_x dgamma"),
    "RoadProfile": dict(
        parameter="kind x_start length depth height amplitude wavelength wavelength_end "
                  "amplitude_ratio sweep_type "
                  "iso_class seed table_file envelope_radius", input="x", output="y_g slope"),
    "TorqueProfile": dict(parameter="table_file torque_scale time_scale", output="T_f T_r"),
    # the gyro slot's connectors (ssp/slots/gyro.json) plus the stand-in's own parameters
    "GyroStabilizer": dict(
        parameter="m g h_g b x_g k_x m_s r_s Omega_s I_g omega_srv omega_n zeta a_c phi_max "
                  "delta_max phi0 M_pulse t_pulse T_pulse",
        input="v a y_v z_v M_dist F_lat enable",
        output="phi phi_dot delta delta_dot M_roll T_gimbal M_pitch M_yaw dN_f_gyro mode "
               "phi_ddot delta_ddot",
        calculatedParameter="I_x H K_p K_d K_c"),
    "HalfVehicleBody": dict(
        parameter="m g x_g h_g b h_p m_uf m_ur I_y k_wf c_wf k_tf k_wr c_wr k_tr yA z_wr x_Pr "
                  "z_Pr BR_rear tyre_lift_off", input="y_gf y_gr a F_D F_r F_link_f",
        output="y_s theta y_uf y_ur z_s omega z_uf z_ur y_vf y_vr wheel_travel_f wheel_travel_r "
               "F_wf F_cf F_wr F_cr F_tf F_tr N_f N_r dN_f dN_r dN_link_r contact_f contact_r "
               "a_s alpha a_uf a_ur",
        calculatedParameter="m_s l_f h_s N_f0 N_r0 tan_xi_R ALR f_heave f_pitch zeta_heave "
                            "zeta_pitch"),
}


@pytest.mark.parametrize("name", NAMES)
def test_validates_without_problems(built_fmus, name):
    assert validate_fmu(str(built_fmus[name])) == []


@pytest.mark.parametrize("name", NAMES)
def test_interface_matches_architecture(built_fmus, name):
    md = read_model_description(str(built_fmus[name]))
    got = {}
    for v in md.modelVariables:
        got.setdefault(v.causality, set()).add(v.name)
    want = {k: set(v.split()) for k, v in ARCHITECTURE[name].items()}
    assert got == want
    assert md.modelName == name and md.coSimulation.modelIdentifier == name


@pytest.mark.parametrize("name", NAMES)
def test_units_and_metadata(built_fmus, name):
    md = read_model_description(str(built_fmus[name]))
    units = {u.name for u in md.unitDefinitions}
    for v in md.modelVariables:
        if v.type == "Real":
            assert v.unit in units, v.name
    for attr in ("description", "author", "version", "license", "generationTool"):
        assert getattr(md, attr), attr
    assert md.defaultExperiment is not None and md.defaultExperiment.stepSize
    cs = md.coSimulation
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    assert cs.canHandleVariableCommunicationStepSize and cs.needsExecutionTool


@pytest.mark.parametrize("name", NAMES)
def test_physics_parameters_come_whole_from_the_parameter_tables(built_fmus, name):
    """Every FMU parameter named like a physics symbol has that symbol's baseline value, unit
    and description (with its thesis source): the FMU cannot drift from newt_physics.parameters."""
    from newt_physics import gyro
    from newt_physics.parameters import parameter_set

    tables = [{p.name: p for p in parameter_set("baseline").parameters()}, gyro.GYRO]
    md = read_model_description(str(built_fmus[name]))
    checked = 0
    for v in md.modelVariables:
        if v.causality != "parameter" or v.type != "Real":
            continue
        p = next((t[v.name] for t in tables if v.name in t), None)
        if p is None:
            continue
        if name == "QuarterCar" and v.name == "N_t0":
            continue
        assert float(v.start) == p.value, v.name
        assert v.unit == p.unit, v.name
        assert v.description.startswith(f"{p.description} ({p.source})"), v.name
        checked += 1
    assert checked >= {"QuarterCar": 5, "RigidLongitudinal": 13, "FrontKinematics": 11,
                       "GyroStabilizer": 16}.get(name, 0)


def test_physical_bounds_in_model_description(built_fmus):
    md = read_model_description(str(built_fmus["QuarterCar"]))
    mins = {v.name: v.min for v in md.modelVariables}
    # FMI's min is inclusive: "> 0" is declared as the smallest positive normal double
    for name in ("m_v", "m_u", "k_w", "k_t"):
        assert mins[name] is not None and float(mins[name]) == sys.float_info.min
    assert mins["c_w"] is not None and float(mins["c_w"]) == 0.0
    md = read_model_description(str(built_fmus["FrontKinematics"]))
    bounds = {v.name: (v.min, v.max) for v in md.modelVariables}
    assert tuple(map(float, bounds["BR_front"])) == (0.0, 1.0)


@pytest.mark.parametrize("name", NAMES)
def test_output_dependencies(built_fmus, name):
    md = read_model_description(str(built_fmus[name]))
    for u in md.outputs:
        assert u.dependencies is not None, f"{u.variable.name}: dependencies missing"
        deps = {d.name for d in u.dependencies}
        assert all(d.causality == "input" for d in u.dependencies)
        assert deps == EXPECTED_DEPENDENCIES[name].get(u.variable.name, set()), u.variable.name
    expected_iu = {v.name for v in md.modelVariables
                   if v.causality in ("output", "calculatedParameter")}
    assert {u.variable.name for u in md.initialUnknowns} == expected_iu


@pytest.mark.parametrize("name", NAMES)
def test_bundle_layout_and_unique_module_names(built_fmus, name):
    with zipfile.ZipFile(built_fmus[name]) as zf:
        files = set(zf.namelist())
        module = zf.read("resources/slavemodule.txt").decode().strip()
        doc = zf.read("documentation/index.html").decode()
        script = zf.read(f"resources/{module}.py").decode()
    stem = build_fmus.FMUS[name][:-3]
    assert module.startswith(stem + "_") and len(module) == len(stem) + 9
    suffix = module[-8:]
    assert f"resources/newt_fmu_base_{suffix}.py" in files
    assert f"resources/newt_physics_{suffix}/__init__.py" in files
    assert "resources/requirements.txt" in files
    # the bundled script imports only the uniquely named copies
    for line in script.splitlines():
        if line.lstrip().startswith(("import ", "from ")) and "newt_" in line:
            assert f"_{suffix}" in line, line
    # so does every shared module, each bundled (every fmus_src module that is no FMU script)
    scripts = {f[:-3] for f in build_fmus.FMUS.values()}
    shared = {p.stem for p in build_fmus.FMUS_SRC.glob("newt_fmu_*.py")} - scripts
    assert shared == set(build_fmus.BASE_MODULES)
    for stem in shared:
        with zipfile.ZipFile(built_fmus[name]) as zf:
            text = zf.read(f"resources/{stem}_{suffix}.py").decode()
        for line in text.splitlines():
            if line.lstrip().startswith(("import ", "from ")) and "newt_" in line:
                assert f"_{suffix}" in line, (stem, line)
    md = read_model_description(str(built_fmus[name]))
    for v in md.modelVariables:
        assert f"<code>{v.name}</code>" in doc
    # the thesis source of the model: chapter 5 models; the gyro stand-in builds on Table 4.1
    assert "Sign conventions" in doc
    assert ("Table 4.1" if name == "GyroStabilizer" else "sec. 5") in doc


def test_torque_profile_bundles_generated_thesis_manoeuvre(built_fmus, tmp_path):
    from newt_physics.manoeuvre import TorqueTable, thesis_manoeuvre

    with zipfile.ZipFile(built_fmus["TorqueProfile"]) as zf:
        (tmp_path / "t.csv").write_bytes(zf.read("resources/thesis_manoeuvre.csv"))
    bundled = TorqueTable.read_csv(tmp_path / "t.csv")
    ref = thesis_manoeuvre().table
    assert bundled.breakpoints() == ref.breakpoints()
    assert list(bundled.T_f) == list(ref.T_f) and list(bundled.T_r) == list(ref.T_r)


def test_rebuild_is_idempotent(built_fmus, tmp_path):
    """A second build of unchanged sources reuses the FMUs (same GUID, 'up to date')."""
    out = built_fmus["RoadProfile"].parent.parent
    results = []
    paths = build_fmus.build_all(out, only=["RoadProfile", "TorqueProfile"], results=results)
    assert all(r.up_to_date for r in results)
    for r in results:
        assert read_model_description(str(paths[r.name])).guid == r.guid


def test_guid_changes_with_the_sources():
    a, b = "a" * 64, "b" * 64
    assert build_fmus.guid_for("QuarterCar", a) != build_fmus.guid_for("QuarterCar", b)
    assert build_fmus.guid_for("QuarterCar", a) == build_fmus.guid_for("QuarterCar", a)


def test_import_rewrite():
    src = ("from newt_fmu_base import NewtFmuBase\nfrom newt_physics import road\n"
           "from newt_physics.errors import X\nimport newt_physics.kinematics as k\n"
           "text = 'newt_physics stays in strings'\n")
    out = build_fmus.rewrite_imports(src, "abcd1234")
    assert "from newt_fmu_base_abcd1234 import" in out
    assert "from newt_physics_abcd1234 import road" in out
    assert "from newt_physics_abcd1234.errors import X" in out
    assert "import newt_physics_abcd1234.kinematics as k" in out
    assert "'newt_physics stays in strings'" in out


def test_unknown_fmu_name_is_reported(tmp_path):
    with pytest.raises(build_fmus.BuildError, match="unknown FMU 'Nope'"):
        build_fmus.build_all(tmp_path, only=["Nope"])


def test_docs_tables_up_to_date():
    """docs/fmus.md carries the generated variable tables of the current sources."""
    path = build_fmus.HERE / "docs" / "fmus.md"
    text = path.read_text()
    head, rest = text.split(build_fmus.DOCS_BEGIN, 1)
    generated = rest.split(build_fmus.DOCS_END, 1)[0]
    assert generated.strip() == build_fmus.markdown_tables().strip(), \
        "run: python build_fmus.py --docs docs/fmus.md"


def test_newt_cosim_build_subcommand(tmp_path, capsys):
    import argparse

    from newt_cosim.ssp import build

    parser = argparse.ArgumentParser()
    build.add_parser(parser.add_subparsers(dest="command"))
    # the PythonFMU set only: the native twins' build is test_build_script_... and tests/native
    args = parser.parse_args(["build", "--out", str(tmp_path), "--only", "RoadProfile",
                              "--no-native"])
    assert args.func(args) == 0
    assert (tmp_path / "fmus" / "RoadProfile.fmu").is_file()
    assert "RoadProfile" in capsys.readouterr().out


def test_failed_build_exits_non_zero_with_the_reason(tmp_path, monkeypatch, capsys):
    """A wrapper whose model description is inconsistent fails the build, naming the cause."""
    src = (build_fmus.FMUS_SRC / "newt_fmu_road_profile.py").read_text()
    broken = src.replace('depends=("x",)),\n        out("slope"',
                         'depends=("kind",)),\n        out("slope"')
    assert broken != src
    fake_src = tmp_path / "src"
    fake_src.mkdir()
    (fake_src / "newt_fmu_road_profile_broken.py").write_text(broken)
    monkeypatch.setattr(build_fmus, "FMUS_SRC", fake_src)
    monkeypatch.setattr(build_fmus, "FMUS", {"RoadProfile": "newt_fmu_road_profile_broken.py"})
    monkeypatch.setattr(build_fmus, "dev_class", lambda name: type("C", (), {
        "documentation_html": staticmethod(lambda: "<html></html>")}))
    monkeypatch.setattr(build_fmus, "build_id", lambda name, res: "f" * 64)
    from newt_cosim.ssp import build  # python build_fmus.py = newt_cosim.ssp.build.main

    code = build.main(["--out", str(tmp_path / "out"), "--no-ssp"])
    err = capsys.readouterr().err
    assert code == 1
    assert "RoadProfile" in err and "depends on non-inputs ['kind']" in err


def _env_without_root() -> dict:
    return {k: v for k, v in os.environ.items() if k != "NEWT_ROOT"}


def test_build_script_builds_the_fmus_and_both_ssps(built_fmus, native_fmus, tmp_path):
    """`python build_fmus.py` (the README's command) builds everything from any working
    directory: the FMUs (both sets up to date here) and, through the application, both SSPs."""
    out = built_fmus["QuarterCar"].parent.parent
    p = subprocess.run([sys.executable, str(build_fmus.HERE / "build_fmus.py"), "--out", str(out)],
                       cwd=tmp_path, env=_env_without_root(), capture_output=True, text=True,
                       timeout=600)
    assert p.returncode == 0, p.stderr
    assert "QuarterCar" in p.stdout and "ok (up to date)" in p.stdout
    for name in ("NewtFrontSuspension", "NewtWithGyro"):
        archive = out / "ssp" / f"{name}.ssp"
        assert archive.is_file() and f"SSP: {archive}" in p.stdout
    with zipfile.ZipFile(out / "ssp" / "NewtFrontSuspension.ssp") as zf:
        assert zf.read("resources/QuarterCar.fmu") == built_fmus["QuarterCar"].read_bytes()


def test_build_fmus_does_not_import_the_application(tmp_path):
    """One import direction: building, validating and documenting FMUs loads no newt_cosim,
    and not the native build either (``build_native`` imports ``build_fmus``, not back)."""
    p = run_script(Path(__file__).parent / "build_alone.py", tmp_path, cwd=tmp_path,
                   env=_env_without_root(), timeout=600)
    assert p.returncode == 0, p.stderr
    loaded = json.loads(p.stdout.strip().splitlines()[-1])
    assert loaded["newt_cosim"] == []
    assert loaded["build_native"] is False
    assert (tmp_path / "fmus" / "RoadProfile.fmu").is_file()


def test_outside_a_source_checkout_the_application_says_so(built_fmus, tmp_path, monkeypatch,
                                                          capsys):
    """Build and ssp/ locations come from NEWT_ROOT or the working directory, never from where
    the package is installed; a job that needs the checkout names what is missing there."""
    from newt_cosim import paths
    from newt_cosim.ssp import build
    from newt_cosim.ssp import generate as ssp_gen
    from newt_cosim.ssp import pack as ssp_pack

    monkeypatch.setenv("NEWT_ROOT", str(tmp_path))
    assert ssp_pack.default_ssp() == tmp_path / "build" / "ssp" / "NewtFrontSuspension.ssp"
    assert paths.runs_dir() == tmp_path / "runs"
    with pytest.raises(paths.SourceCheckoutError,
                       match=r"packing the SSP needs the Newt source checkout, but \$NEWT_ROOT = "
                             r".* has no build_fmus.py, fmus_src, ssp: run it from the repository "
                             r"root or set NEWT_ROOT to it"):
        ssp_pack.pack_ssp(built_fmus, tmp_path / "x.ssp")
    assert ssp_gen.main(["--check"]) == 2
    assert capsys.readouterr().err.startswith(
        "error[checkout]: python -m newt_cosim.ssp.generate needs")
    monkeypatch.delitem(sys.modules, "build_fmus")  # the one loader, not the test's sys.path
    with pytest.raises(paths.SourceCheckoutError, match="building the FMUs needs"):
        build.load_build_fmus()
    for argv, code, start in [
            (["build"], 2, "error[checkout]: newt-cosim build: building the FMUs"),
            (["run", "--stop-time", "0.1"], 1, "error[build]: no SSP given")]:
        p = subprocess.run([sys.executable, "-m", "newt_cosim", *argv], cwd=tmp_path,
                           env=_env_without_root(), capture_output=True, text=True, timeout=120)
        assert p.returncode == code and p.stderr.startswith(start), p.stderr
        assert len(p.stderr.strip().splitlines()) == 1, p.stderr


def test_every_real_input_and_output_declares_a_nominal(built_fmus):
    """FMI nominal on every Real input and output (the error-controlled master's absolute
    floor, a tool's absolute tolerance): positive and finite, in the model description."""
    from fmpy import read_model_description

    for name, path in built_fmus.items():
        md = read_model_description(str(path))
        for v in md.modelVariables:
            if v.type == "Real" and v.causality in ("input", "output"):
                assert v.nominal is not None, f"{name}.{v.name} declares no nominal"
                assert 0 < float(v.nominal) < float("inf"), f"{name}.{v.name}"


def test_an_fmu_run_before_the_build_does_not_strip_its_binaries(built_fmus, tmp_path):
    """A PythonFMU run in the building process leaves the FMU's bundled pythonfmu (no wrapper
    binaries) as ``sys.modules['pythonfmu']``; the build still takes the installed package's
    builder, so the FMU has its binaries (a build after such a run, as an xdist worker's
    session build can be, used to write FMUs with no ``binaries/`` at all)."""
    p = run_script(Path(__file__).parent / "build_after_run.py", built_fmus["RoadProfile"],
                   tmp_path, cwd=tmp_path, timeout=600)
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout.strip().splitlines()[-1])
    assert "/resources/pythonfmu/" in out["shadowed"]      # the situation really arose
    assert "binaries/linux64/TorqueProfile.so" in out["binaries"]
    assert "binaries/win64/TorqueProfile.dll" in out["binaries"]
