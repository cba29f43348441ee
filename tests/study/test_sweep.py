"""Design studies: spec parsing and sampling, run keys, derived parameters, Dask vs serial runs,
failure recording, resume, plots, and optimize-geometry's parameter set (newt_cosim.study,
study_newt.application, ssp.physics_params, study_newt.kpis, thesis.optimize_geometry).

Runs are kept tiny: the braking scenario from 18.5 s (1 s before the brake onset) to 21 s at
2 ms, so a whole co-simulation is ~0.2 s.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from newt_cosim import study
from newt_cosim.ssp import pack as ssp_pack
from newt_cosim.ssp import physics_params
from newt_cosim.study import keys
from newt_cosim.study_newt.application import APPLICATION as NEWT
from newt_cosim.thesis import optimize_geometry
from newt_physics import kinematics, longitudinal, optimisation
from newt_physics.parameters import parameter_set

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def ssp(built_fmus, tmp_path_factory) -> Path:
    return ssp_pack.pack_ssp(built_fmus, tmp_path_factory.mktemp("sweep") / "Newt.ssp")


@pytest.fixture(scope="module")
def client():
    """One LocalCluster of 2 single-threaded worker processes for the module."""
    from dask.distributed import Client

    cluster = study.dispatch.local_cluster(2)
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


def _study(ssp, parameters, kpis=("dive_braking", "stopping_distance", "spring_share_braking",
                                  "f_n", "max(QuarterCar.F_t)"), **entries):
    d = {"study": {"name": "t", "application": "newt", "system": str(ssp), "scenario": "braking",
                   "kpis": list(kpis), **entries},
         "simulation": {"step": 0.002, "stop_time": 21.0},
         "parameters": parameters}
    return study.study_from_dict(d)


# ------------------------------------------------------------------------------ spec, sampling

def test_ranges_grid_order_and_zip():
    s = study.study_from_dict({"parameters": {
        "A.x": {"start": 1.0, "stop": 2.0, "num": 3}, "B.y": {"start": 0, "stop": 10, "step": 5},
        "C.k": ["a", "b"]}})
    assert s.axes[0].values == (1.0, 1.5, 2.0)
    assert s.axes[1].values == (0, 5, 10)
    runs = study.sample(s)
    assert len(runs) == 3 * 3 * 2
    assert runs[0] == {"A.x": 1.0, "B.y": 0, "C.k": "a"} and runs[1]["C.k"] == "b"  # last fastest
    z = study.study_from_dict({"parameters": {"A.x": [1, 2], "B.y": [3, 4]},
                               "sampling": {"method": "zip"}})
    assert study.sample(z) == [{"A.x": 1, "B.y": 3}, {"A.x": 2, "B.y": 4}]


def test_latin_hypercube_is_stratified_and_seeded():
    spec = {"parameters": {"A.x": {"low": 0.5, "high": 0.6}, "B.y": {"low": -1.0, "high": 1.0}},
            "sampling": {"method": "lhs", "samples": 7, "seed": 3}}
    runs = study.sample(study.study_from_dict(spec))
    assert runs == study.sample(study.study_from_dict(spec))
    for name, lo, hi in (("A.x", 0.5, 0.6), ("B.y", -1.0, 1.0)):
        u = np.array([(r[name] - lo) / (hi - lo) for r in runs])
        # Latin hypercube: exactly one sample in each of the 7 strata of every dimension
        assert sorted(np.floor(u * 7).astype(int)) == list(range(7))


@pytest.mark.parametrize("spec, words", [
    ({"parameters": {}}, ["no varied parameters"]),
    ({"parameters": {"A.x": []}}, ["parameters.A.x", "empty"]),
    ({"parameters": {"A.x": {"start": 0, "stop": 1}}}, ["parameters.A.x", "num or step"]),
    ({"parameters": {"A.x": {"low": 1, "high": 0}}, "sampling": {"method": "lhs", "samples": 2}},
     ["parameters.A.x", "must be > low"]),
    ({"parameters": {"A.x": [1, 2]}, "sampling": {"method": "lhs", "samples": 2}},
     ["parameters.A.x", "low and high"]),
    ({"parameters": {"A.x": [1, 2], "B.y": [1]}, "sampling": {"method": "zip"}},
     ["zip", "A.x: 2", "B.y: 1"]),
    ({"parameters": {"A.x": [1]}, "simulation": {"stepp": 1}}, ["simulation", "stepp"]),
    ({"parameters": {"A.x": [1]}, "sampling": {"method": "sobol"}}, ["sobol"]),
    ({"parameters": {"A.x": [1]}, "simulation": {"tolerance": -1e-3}},
     ["simulation", "tolerance = -0.001 must be a positive"]),
    ({"parameters": {"A.x": [1]}, "simulation": {"tolerance": "tight"}},
     ["simulation", "tolerance = 'tight'"]),
    ({"parameters": {"A.x": [1]},
      "simulation": {"tolerance": 1e-3, "min_step": 0.1, "max_step": 0.01}},
     ["simulation", "min_step = 0.1 is larger than max_step = 0.01"]),
    ({"parameters": {"A.x": [1]}, "simulation": {"max_step": 0.01}},
     ["simulation", "need a tolerance"]),
    ({"parameters": {"A.x": [1]}, "simulation": {"isolate": "QuarterCar"}},
     ["simulation", "isolate = 'QuarterCar' must be \"all\" or a list"]),
    ({"parameters": {"A.x": [1]}, "simulation": {"call_timeout": 5}},
     ["simulation", "call_timeout needs isolate"]),
    ({"parameters": {"A.x": [1]}, "simulation": {"isolate": "all", "call_timeout": 0}},
     ["simulation", "call_timeout = 0 must be a positive"]),
])
def test_bad_specs_name_the_key(spec, words):
    with pytest.raises(study.StudyError) as e:
        study.study_from_dict(spec, "spec.toml")
    for w in words:
        assert w in str(e.value)
    assert "spec.toml" in str(e.value)


def test_newt_check_refuses_unknown_names(ssp):
    for params, words in [({"vehicle.hg": [1.0]}, ["vehicle.hg", "not a physics parameter"]),
                          ({"Chassis.m": [1.0]}, ["Chassis.m", "Component.variable"]),
                          ({"pre": ["optimise"]}, ["unknown pre-step", "optimise"])]:
        with pytest.raises(study.StudyError) as e:
            NEWT.check(_study(ssp, params))
        assert all(w in str(e.value) for w in words)
    with pytest.raises(study.StudyError, match="unknown KPI 'dive'"):
        NEWT.check(_study(ssp, {"vehicle.h_g": [0.5]}, kpis=["dive"]))


def test_run_key_depends_on_every_input():
    s = study.study_from_dict({"parameters": {"A.x": [1.0]}})
    base = study.run_inputs(s, {"A.x": 1.0}, "sha", None)
    k = study.run_key(base)
    assert k == study.run_key(json.loads(json.dumps(base)))   # stable through JSON
    for change in [{"params": {"A.x": 1.0000000000000002}}, {"system_sha256": "other"},
                   {"fixed": {"B.y": 1}}, {"simulation": {"step": 1e-3}}, {"pre": "x"},
                   {"scenario": "braking"}, {"parameter_set": "p"}]:
        assert study.run_key({**base, **change}) != k, change


# ------------------------------------------------------------------------------ derived params

def test_cog_height_reaches_both_components_and_mass_reaches_static_load():
    base = parameter_set("baseline")
    ps, _ = physics_params.apply_assignments(base, ["vehicle.h_g=0.61"])
    ch = physics_params.changed_component_values(base, ps, touched=["h_g"])
    assert ch == {"RigidLongitudinal.h_g": 0.61, "FrontKinematics.h_g": 0.61}
    ps, _ = physics_params.apply_assignments(base, [("vehicle.x_g", 1.5), ("m", 330.0)])
    ch = physics_params.changed_component_values(base, ps, touched=["x_g", "m"])
    assert set(ch) == {"RigidLongitudinal.x_g", "RigidLongitudinal.m", "QuarterCar.N_t0"}
    # the derived static tyre load is the rigid model's front load: with the rear load it
    # carries the whole weight (flat road, standstill)
    veh = longitudinal.VehicleParams.from_mapping(ps)
    _, N_r0 = longitudinal.static_loads(veh)
    assert ch["QuarterCar.N_t0"] + N_r0 == pytest.approx(330.0 * base["g"], rel=1e-12)
    with pytest.raises(ValueError, match="reaches no FMU parameter"):
        physics_params.changed_component_values(base, base.with_overrides(mu_t=0.9), ["mu_t"])


def test_physics_round_trip_and_contradiction():
    base = parameter_set("baseline")
    ps = base.with_overrides(h_g=0.6, L1=0.45)
    back = physics_params.physics_from_component_values(physics_params.component_values(ps), base)
    assert back["h_g"] == 0.6 and back["L1"] == 0.45
    with pytest.raises(ValueError, match="RigidLongitudinal.h_g"):
        physics_params.physics_from_component_values(
            {"RigidLongitudinal.h_g": 0.5, "FrontKinematics.h_g": 0.6}, base)


def test_braking_scenario_starts_at_the_forward_model_state(ssp):
    s = _study(ssp, {"vehicle.h_g": [0.56]})
    plan = NEWT.expand(study.plan_runs(s)[0]["run"])
    sim = plan.simulate
    assert sim["start_time"] == pytest.approx(18.5) and sim["step"] == 0.002
    assert round((sim["stop_time"] - sim["start_time"]) / 0.002) * 0.002 == pytest.approx(2.5)
    # at cruise (before braking) the forward model holds 100 kph
    assert sim["overrides"]["RigidLongitudinal.v0"] == pytest.approx(100 / 3.6, rel=1e-9)


# ------------------------------------------------------------------------------ running

def test_dask_grid_equals_serial_runs(ssp, client, tmp_path):
    s = _study(ssp, {"vehicle.h_g": [0.51, 0.61], "QuarterCar.c_w": [1200.0, 1800.0]})
    serial = study.run_study(s, tmp_path / "serial", serial=True, progress=False, plots=False)
    dask = study.run_study(s, tmp_path / "dask", client=client, progress=False, plots=False)
    assert serial.executed == dask.executed == 4
    assert len({r["worker"] for r in dask.rows}) == 2          # both workers took runs
    assert {r["worker"] for r in serial.rows} == {f"{os.uname().nodename}:{os.getpid()}"}
    for a, b in zip(serial.rows, dask.rows, strict=True):
        assert a["status"] == b["status"] == "ok", (a["error"], b["error"])
        assert a["key"] == b["key"]
        for k in s.kpis:
            assert a[k] == b[k] or (math.isnan(a[k]) and math.isnan(b[k])), k  # bit-identical
    # physical sanity: a higher CoG dives more with the same geometry (more load transfer,
    # same linkage force); the quarter car's own share matches the kinematic load split in
    # the quasi-steady window (both computed independently from the run)
    rows = {(r["vehicle.h_g"], r["QuarterCar.c_w"]): r for r in dask.rows}
    assert rows[0.61, 1200.0]["dive_braking"] > rows[0.51, 1200.0]["dive_braking"] > 0
    assert math.isnan(rows[0.51, 1200.0]["stopping_distance"])       # stops after 21 s
    assert "stopping_distance: the vehicle did not stop" in rows[0.51, 1200.0]["notes"]


def test_spring_share_two_ways_and_pothole_kpi_unavailable(ssp, tmp_path):
    s = _study(ssp, {"QuarterCar.k_w": [25000.0]},
               kpis=["spring_share_braking", "spring_share_braking_qc", "ADR_braking",
                     "peak_tyre_load_pothole", "f_n", "zeta"])
    r = study.run_study(s, tmp_path, serial=True, progress=False, plots=False).rows[0]
    assert r["status"] == "ok"
    assert r["spring_share_braking_qc"] == pytest.approx(r["spring_share_braking"], rel=0.02)
    assert 0.0 < r["spring_share_braking"] < 1.0 - 0.9 * r["ADR_braking"]
    assert math.isnan(r["peak_tyre_load_pothole"]) and "no road event" in r["notes"]
    # Table 5.10: f_n = 2.043 Hz, zeta = 0.401 for the baseline quarter car
    assert r["f_n"] == pytest.approx(2.043, abs=5e-4)
    assert r["zeta"] == pytest.approx(0.401, abs=5e-4)


def test_error_controlled_runs_in_a_study(ssp, tmp_path):
    """[simulation] tolerance = ... runs every study run with the error-controlled master (Newt
    default max step 10 ms): same KPIs as the fixed-step run within the tolerance's reach."""
    kpis = ("dive_braking", "spring_share_braking", "max(QuarterCar.F_t)")
    fixed = _study(ssp, {"QuarterCar.k_w": [25000.0]}, kpis=kpis)
    adaptive = study.study_from_dict({**{"study": {"name": "t", "application": "newt",
                                                   "system": str(ssp), "scenario": "braking",
                                                   "kpis": list(kpis)}},
                                      "simulation": {"tolerance": 3e-3, "stop_time": 21.0,
                                                     "extrapolation": 1},
                                      "parameters": {"QuarterCar.k_w": [25000.0]}})
    plan = NEWT.expand(keys.run_inputs(adaptive, {"QuarterCar.k_w": 25000.0}, "", None))
    # the max step is the system's own (its SSD's errorControl annotation), not the study's
    assert plan.simulate["tolerance"] == 3e-3 and "max_step" not in plan.simulate
    from orchestrator import open_ssp, read_ssd
    from orchestrator.adaptive import ssd_error_control
    with open_ssp(ssp) as pkg:
        assert ssd_error_control(read_ssd(pkg.ssd_path)) == {"max_step": 0.010}
    rf = study.run_study(fixed, tmp_path / "f", serial=True, progress=False, plots=False).rows[0]
    ra = study.run_study(adaptive, tmp_path / "a", serial=True, progress=False,
                         plots=False).rows[0]
    assert rf["status"] == "ok" and ra["status"] == "ok", ra.get("notes")
    assert ra["spring_share_braking"] == pytest.approx(rf["spring_share_braking"], rel=0.02)
    assert ra["dive_braking"] == pytest.approx(rf["dive_braking"], rel=0.02)
    assert ra["max(QuarterCar.F_t)"] == pytest.approx(rf["max(QuarterCar.F_t)"], rel=0.05)


def test_failing_run_is_recorded_and_resume_skips_finished(ssp, client, tmp_path):
    s = _study(ssp, {"QuarterCar.k_w": [25000.0, -1000.0, 30000.0]},
               kpis=["dive_braking"])
    res = study.run_study(s, tmp_path, client=client, progress=False, plots=False)
    st = [r["status"] for r in res.rows]
    assert st == ["ok", "failed", "ok"]
    bad = res.rows[1]
    assert "k_w" in bad["error"] and "-1000" in bad["error"] and math.isnan(bad["dive_braking"])
    table = study.read_table(tmp_path)
    assert [r["status"] for r in table] == st and table[1]["error"] == bad["error"]
    assert (tmp_path / "results.csv").read_text().count("\n") == 4
    # resume: nothing reruns; the failure stays recorded unless --retry-failed
    again = study.run_study(s, tmp_path, client=client, progress=False, plots=False)
    assert (again.executed, again.skipped) == (0, 3)
    assert ([r["dive_braking"] for r in again.rows][::2]
            == [r["dive_braking"] for r in res.rows][::2])
    retry = study.run_study(s, tmp_path, client=client, progress=False, plots=False,
                            retry_failed=True)
    assert (retry.executed, retry.skipped) == (1, 2)
    # a grown study only runs the new point
    s2 = _study(ssp, {"QuarterCar.k_w": [25000.0, -1000.0, 30000.0, 35000.0]},
                kpis=["dive_braking"])
    grown = study.run_study(s2, tmp_path, client=client, progress=False, plots=False)
    assert (grown.executed, grown.skipped) == (1, 3)
    lines = (tmp_path / "runs.jsonl").read_text().splitlines()
    assert len(lines) == 3 + 1 + 1


def test_pre_step_geometry_and_keep_runs(ssp, tmp_path):
    s = _study(ssp, {"vehicle.h_g": [0.61]}, kpis=["ADR_min_design", "ADR_max_design"],
               pre="optimize-geometry")
    res = study.run_study(s, tmp_path, serial=True, keep_runs=True, progress=False, plots=False)
    r = res.rows[0]
    assert r["status"] == "ok" and r["pre.success"] is True
    lim = optimisation.Limits()
    # the co-simulated geometry (read back from the run's manifest) meets eq. 5.55/5.56
    assert lim.ADR_min - 1e-9 <= r["ADR_min_design"] and r["ADR_max_design"] <= lim.ADR_max + 1e-9
    man = json.loads((tmp_path / "runs" / r["key"] / "manifest.json").read_text())
    assert man["parameters"]["FrontKinematics.L1"]["value"] == r["pre.L1"]
    assert man["parameters"]["FrontKinematics.h_g"]["value"] == 0.61
    assert man["parameters"]["RigidLongitudinal.h_g"]["value"] == 0.61
    # the pre-step's columns are described, with the units of the optimisation's own tables
    import csv
    with open(tmp_path / "columns.csv", newline="") as fh:
        cols = {c["column"]: c for c in csv.DictReader(fh)}
    margins = [c for c in cols if c.startswith("pre.margin_")]
    assert len(margins) == 5
    for c in margins:
        assert cols[c]["unit"] == optimisation.evaluate_design(
            kinematics.Geometry.from_mapping(parameter_set("baseline"))).constraints[c[11:]].unit
    assert {cols[f"pre.{k}"]["unit"] for k in ("L1", "L2", "L3", "L4", "y0s")} == {"m"}
    assert cols["pre.phi"]["unit"] == "rad" and "eq. 5.53" in cols["pre.objective"]["description"]


def test_plots_line_heat_and_series(tmp_path):
    from newt_cosim.study import plots as study_plots

    one = study.study_from_dict({"study": {"kpis": ["k"]}, "parameters": {"A.x": [1.0, 2.0, 3.0]}})
    rows = [{"A.x": x, "k": x * x, "status": "ok" if x < 3 else "failed"} for x in (1.0, 2.0, 3.0)]
    assert study_plots.plot_study(one, rows, tmp_path / "a")[0].name == "kpis.png"
    two = study.study_from_dict({"study": {"kpis": ["k"]},
                                 "parameters": {"A.x": [1.0, 2.0, 3.0], "B.y": [1.0, 2.0, 3.0]}})
    rows = [{"A.x": a, "B.y": b, "k": a * b, "status": "ok"} for a in (1.0, 2.0, 3.0)
            for b in (1.0, 2.0, 3.0)]
    assert study_plots.plot_study(two, rows, tmp_path / "b")[0].name == "heatmap.png"
    cat = study.study_from_dict({"study": {"kpis": ["k"]},
                                 "parameters": {"A.x": [1.0, 2.0], "pre": ["none", "x"]}})
    rows = [{"A.x": a, "pre": p, "k": a, "status": "ok"} for a in (1.0, 2.0) for p in ("none", "x")]
    assert study_plots.plot_study(cat, rows, tmp_path / "c")[0].is_file()


# ------------------------------------------------------------------------------ optimize-geometry

def test_optimize_geometry_ssv_is_valid_and_runs(ssp, tmp_path):
    import fmpy.ssp
    from lxml import etree

    from orchestrator import simulate

    out = tmp_path / "g.ssv"
    code = optimize_geometry.main(["optimize-geometry", "--set", "vehicle.h_g=0.61", "--out",
                                   str(out), "--quiet"])
    assert code == 0
    xsd = Path(fmpy.ssp.__file__).parent / "schema" / "SystemStructureParameterValues.xsd"
    schema = etree.XMLSchema(etree.parse(str(xsd)))
    assert schema.validate(etree.parse(str(out))), schema.error_log
    # provenance: inputs and every constraint with a non-negative margin
    doc = etree.parse(str(out))
    ns = {"n": optimize_geometry._NS}
    assert doc.find(".//n:Input[@name='h_g']", ns).get("value") == "0.61"
    margins = {c.get("name"): float(c.get("margin")) for c in doc.iterfind(".//n:Constraint", ns)}
    assert set(margins) == {"ADR_min", "ADR_max", "gamma_max", "dWT_x", "dgamma_max"}
    assert min(margins.values()) >= -1e-9
    # the file's geometry, evaluated independently, is feasible for h_g = 0.61
    ps = physics_params.base_physics(str(out))
    assert ps["h_g"] == 0.61
    from newt_physics.kinematics import Geometry

    ev = optimisation.evaluate_design(Geometry.from_mapping(ps), ps["BR_front"], ps["b"], 0.61)
    assert ev.feasible
    # and `run --parameter-set FILE.ssv` uses it
    res = simulate(ssp, stop_time=0.02, step=0.002, parameter_set=str(out), progress=False)
    p = res.manifest["parameters"]
    assert p["FrontKinematics.L1"]["value"] == ps["L1"]
    assert "g.ssv" in p["FrontKinematics.L1"]["source"]
    assert p["RigidLongitudinal.h_g"]["value"] == 0.61


def test_optimize_geometry_bad_set_is_a_clear_error(tmp_path, capsys):
    code = optimize_geometry.main(["optimize-geometry", "--set", "h_gg=1", "--out",
                                   str(tmp_path / "x.ssv")])
    assert code == 2
    assert "h_gg" in capsys.readouterr().err
    assert not (tmp_path / "x.ssv").exists()


def test_example_spec_parses_and_checks(ssp):
    s = study.load_study(ROOT / "examples" / "cog_height_dive.toml")
    s.system = str(ssp)
    NEWT.check(s)
    assert len(study.sample(s)) == 6


def test_local_cluster_workers_get_the_sweep_config_and_warm_up(client):
    """The nannies must hand WORKER_CONFIG to their worker processes (else the settings would
    only reach the client), and warm_up imports the application in every worker."""
    import dask

    def worker_config():
        return {k: dask.config.get(k) for k in study.dispatch.WORKER_CONFIG}

    got = client.run(worker_config)
    assert len(got) == 2
    for cfg in got.values():
        assert cfg == study.dispatch.WORKER_CONFIG
    pids = client.run(study.dispatch.warm_up, "newt")
    assert len(set(pids.values())) == 2
    loaded = client.run(lambda: "newt_cosim.study_newt.application" in __import__("sys").modules)
    assert all(loaded.values())


def test_results_table_carries_units_and_descriptions(ssp, tmp_path):
    """columns.csv and the Parquet field metadata give every column a unit and a meaning,
    taken from the physics table (vehicle.*), the FMUs' model descriptions (Component.variable
    and KPI expressions) and the KPI definitions."""
    import csv

    import pyarrow.parquet as pq

    s = _study(ssp, {"vehicle.h_g": [0.56], "QuarterCar.c_w": [1500.0]},
               kpis=["dive_braking", "f_n", "max(QuarterCar.F_t)"])
    study.run_study(s, tmp_path, serial=True, progress=False, plots=False)
    with open(tmp_path / "results.csv", newline="") as fh:
        header = next(csv.reader(fh))
    with open(tmp_path / "columns.csv", newline="") as fh:
        cols = {r["column"]: r for r in csv.DictReader(fh)}
    assert list(cols) == header
    base = parameter_set("baseline")
    # the FMU's unit of c_w and the physics table's unit are kept separately: they must agree
    assert cols["QuarterCar.c_w"]["unit"] == base.meta("c_w").unit == "N.s/m"
    assert cols["vehicle.h_g"]["unit"] == base.meta("h_g").unit == "m"
    assert base.meta("h_g").description in cols["vehicle.h_g"]["description"]
    assert cols["dive_braking"]["unit"] == "m" and "dive" in cols["dive_braking"]["description"]
    assert cols["f_n"]["unit"] == "Hz"
    assert cols["max(QuarterCar.F_t)"]["unit"] == "N"
    assert cols["max(QuarterCar.F_t)"]["description"].startswith("maximum of QuarterCar.F_t")
    assert cols["wall_time_s"]["unit"] == "s"
    assert all(cols[c]["description"] for c in header)            # nothing left undescribed
    schema = pq.read_schema(tmp_path / "results.parquet")
    for c in header:
        md = schema.field(c).metadata
        assert md[b"unit"].decode() == cols[c]["unit"], c
        assert md[b"description"].decode() == cols[c]["description"], c


_TWIN_TOML = """
[study]
name = "twin"
application = "newt"
scenario = "braking"
kpis = ["dive_braking", "max(QuarterCar.F_t)"]
[simulation]
step = 0.002
[fixed]
"QuarterCar.tyre_lift_off" = false
[parameters]
"QuarterCar.k_w" = { start = 20e3, stop = 30e3, num = 3 }
"vehicle.h_g" = [0.51, 0.61]
[sampling]
method = "grid"
"""

_TWIN_YAML = """
study:
  name: twin
  application: newt
  scenario: braking
  kpis: [dive_braking, "max(QuarterCar.F_t)"]
simulation: {step: 0.002}
fixed:
  QuarterCar.tyre_lift_off: false
parameters:
  QuarterCar.k_w: {start: 20e3, stop: 30e3, num: 3}   # 20e3: a float, as in TOML
  vehicle.h_g: [0.51, 0.61]
sampling: {method: grid}
"""


def test_yaml_spec_is_the_same_study_as_its_toml_twin(ssp, tmp_path):
    (tmp_path / "s.toml").write_text(_TWIN_TOML)
    (tmp_path / "s.yaml").write_text(_TWIN_YAML)
    a, b = (study.load_study(tmp_path / n, "newt") for n in ("s.toml", "s.yaml"))
    for s in (a, b):
        s.system = str(ssp)
    da, db = a.as_dict(), b.as_dict()
    da.pop("path", None), db.pop("path", None)
    assert da == db
    assert b.axes[0].values == (20000.0, 25000.0, 30000.0)
    assert [t["key"] for t in study.plan_runs(a)] == [t["key"] for t in study.plan_runs(b)]
    ex = study.load_study(ROOT / "examples" / "kw_cw_pothole.yaml", "newt")
    ex.system = str(ssp)
    NEWT.check(ex)
    assert len(study.sample(ex)) == 12 and 25000.0 in ex.axes[0].values


@pytest.mark.parametrize("text, words", [
    ("study:\n  name: a\n  name: b\n", ["twice", "'name'", "line 3"]),
    ("study: [a\n", ["invalid YAML", "line 2"]),
    ("- study\n", ["mapping of tables", "list"]),
    ("parameters:\n  QuarterCar.tyre_lift_off: [on, off]\n", None),
])
def test_yaml_gotchas_are_errors_or_read_literally(tmp_path, text, words):
    p = tmp_path / "bad.yml"
    p.write_text(text)
    if words is None:      # YAML 1.1 would make these booleans; a spec reads them as text
        assert study.load_study(p).axes[0].values == ("on", "off")
        return
    with pytest.raises(study.StudyError) as ei:
        study.load_study(p)
    msg = str(ei.value)
    assert str(p) in msg and all(w in msg for w in words), msg


def _select_study(select, kpis=("f_n", "dive_braking")):
    return study.study_from_dict({"study": {"kpis": list(kpis)},
                                  "parameters": {"A.k": [1.0, 2.0, 3.0, 4.0]},
                                  "select": select})


def test_select_picks_the_best_qualifying_run_by_brute_force():
    st = _select_study({"minimize": "dive_braking", "where": ["f_n >= 1.5", "f_n<2.0"]})
    nan = float("nan")
    rows = [  # (f_n, dive, status)
        {"run": 0, "key": "a", "A.k": 1.0, "f_n": 1.4, "dive_braking": 0.001, "status": "ok"},
        {"run": 1, "key": "b", "A.k": 2.0, "f_n": 1.6, "dive_braking": 0.004, "status": "ok"},
        {"run": 2, "key": "c", "A.k": 3.0, "f_n": 1.9, "dive_braking": 0.003, "status": "ok"},
        {"run": 3, "key": "d", "A.k": 4.0, "f_n": 1.7, "dive_braking": 0.002, "status": "failed"},
        {"run": 4, "key": "e", "A.k": 5.0, "f_n": nan, "dive_braking": 0.0, "status": "ok"},
        {"run": 5, "key": "f", "A.k": 6.0, "f_n": 2.0, "dive_braking": 0.0005, "status": "ok"},
    ]
    sel = study.select_run(st, rows)
    # brute force: ok rows, finite values, 1.5 <= f_n < 2.0
    ok = [r for r in rows if r["status"] == "ok" and 1.5 <= r["f_n"] < 2.0]
    want = min(ok, key=lambda r: r["dive_braking"])
    assert sel["best"]["run"] == want["run"] == 2 and sel["candidates"] == len(ok) == 2
    assert sel["best"]["parameters"] == {"A.k": 3.0}
    top = study.select_run(_select_study({"maximize": "dive_braking"}), rows)
    assert top["best"]["run"] == 1                      # the failed run's value is ignored
    none = study.select_run(_select_study({"minimize": "f_n", "where": "f_n > 9"}), rows)
    assert none["best"] is None and "f_n > 9.0" in none["reason"]
    assert "none of the 4 ok runs" in study.format_selection(none)


@pytest.mark.parametrize("select, words", [
    ({"minimize": "f_n", "maximize": "f_n"}, ["exactly one"]),
    ({"minimize": "stopping_distance"}, ["'stopping_distance' is not a KPI"]),
    ({"minimize": "f_n", "where": ["f_n ~ 2"]}, ["'f_n ~ 2' is not 'column <op> number'"]),
    ({"minimize": "f_n", "where": ["zeta < 1"]}, ["'zeta' is not a KPI", "select.where"]),
    ({"minimize": "f_n", "order": "x"}, ["minimize or maximize"]),
])
def test_bad_select_names_the_key(select, words):
    with pytest.raises(study.StudyError) as ei:
        _select_study(select)
    assert all(w in str(ei.value) for w in words), str(ei.value)


def test_select_answers_after_the_sweep_without_changing_run_keys(ssp, tmp_path, capsys):
    spec = {"study": {"name": "sel", "application": "newt", "system": str(ssp),
                      "scenario": "braking", "kpis": ["dive_braking", "f_n"]},
            "simulation": {"step": 0.002, "stop_time": 20.5},
            "parameters": {"vehicle.k_w": [20000.0, 25000.0, 30000.0]}}
    plain = study.study_from_dict(spec)
    st = study.study_from_dict({**spec, "select": {"minimize": "dive_braking",
                                                   "where": ["f_n <= 2.1"]}})
    assert [t["key"] for t in study.plan_runs(plain)] == [t["key"] for t in study.plan_runs(st)]
    res = study.run_study(st, tmp_path, serial=True, progress=False, plots=False)
    sel = json.loads((tmp_path / "selection.json").read_text())
    table = study.read_table(tmp_path)
    ok = [r for r in table if r["f_n"] <= 2.1]
    assert len(ok) == 2                       # f_n rises with k_w: 1.84, 2.04 Hz qualify
    want = min(ok, key=lambda r: r["dive_braking"])
    assert sel["best"]["key"] == want["key"] and sel["unit"] == "m"
    assert res.selection == sel
    # the stiffer spring dives less, so the stiffest qualifying spring wins
    assert sel["best"]["parameters"] == {"vehicle.k_w": 25000.0}
