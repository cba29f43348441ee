"""Reliability battery: every bad input is refused before any step, with one clear line that
names the file / element / component / variable / value, and a distinct exit code per kind.

Each case builds its own malformed SSP, FMU or argument list in a temporary folder and runs the
CLI in-process (``python -m orchestrator run`` = ``orchestrator.cli.main``; Newt physics cases
through ``newt-cosim run`` = ``newt_cosim.run.main``). Checked for every case: the exit code of
the error class, exactly one ``error[...]`` line on stderr, the message pattern, no results row
simulated, and no temporary extraction folder left behind. A few cases run as real subprocesses
to check the process exit code and that nothing but that line reaches stderr.
"""
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from orch_testlib import (
    fmus,  # noqa: F401 (fixture)
    oscillator_ssp,
)
from orchestrator import cli as orch_cli
from orchestrator.cli import EXIT_CODES
from reltest_lib import (
    FAULT_CONNECTORS,
    OSC_CONNECTORS,
    connector,
    patch_zip,
    private_tmp,  # noqa: F401 (fixture)
    rel_fault_fmu,  # noqa: F401 (fixture)
    rel_newt_ssp,  # noqa: F401 (fixture)
    run_cli,
    write_ssp,
    zip_folder,
)

PY = sys.executable
SSP_ERR, UNSAFE, CONN, PARAM, FMU, SIM, INIT, OUT, USAGE = (
    EXIT_CODES[k] for k in ("SSPError", "UnsafeArchiveError", "ConnectionError_",
                            "ParameterError", "FMUError", "SimulationError",
                            "InitialisationError", "OutputError", "usage"))


class Ctx:
    """What a case builder gets: a temp folder, the test FMUs, and a good SSP to break."""

    def __init__(self, tmp, fmus, fault):
        self.tmp, self.fmus, self.fault = Path(tmp), fmus, fault

    def good(self, name="osc"):
        """The two-mass oscillator SSP folder (DefaultExperiment 0..2 s) and its archive."""
        return oscillator_ssp(self.tmp / name, self.fmus)

    def gain_ssp(self, connections, g_connectors=None, a_connectors=None, name="sys"):
        g = g_connectors or [connector("u", "input", unit="m"), connector("y", "output", unit="m"),
                             connector("n_in", "input", "Integer")]
        return write_ssp(self.tmp / name, [("A", "orchtest_oscillator",
                                            a_connectors or OSC_CONNECTORS, ""),
                                           ("G", "orchtest_gain", g, "")],
                         connections, fmus=self.fmus, default=(0.0, 1.0))

    def broken_ssd(self, old, new, name="bad", member="SystemStructure.ssd"):
        """The good SSP with one text replacement in its SSD (or another member), re-zipped as
        NAME.ssp."""
        folder = self.tmp / "good"
        oscillator_ssp(folder, self.fmus)
        ssd = folder / member
        text = ssd.read_text()
        assert old in text
        ssd.write_text(text.replace(old, new, 1))
        return zip_folder(folder, self.tmp / f"{name}.ssp")

    def fmu_system(self, fmu_path, name="f"):
        """One component F from a (patched) fault FMU, archive NAME.ssp."""
        return write_ssp(self.tmp / name, [("F", "f", FAULT_CONNECTORS, "")], [],
                         fmus={"f": fmu_path}, default=(0.0, 1.0))

    def patched_fmu(self, transform=None, drop=(), add=(), name="reltest_fault.fmu"):
        d = self.tmp / "patched"
        d.mkdir(exist_ok=True)
        return patch_zip(self.fault, d / name, transform, drop, add)

    def csv(self, name, text):
        p = self.tmp / name
        p.write_text(text)
        return p


def md_sub(pattern, repl):
    """A patch_zip transform that edits modelDescription.xml with a regex."""
    def transform(name, data):
        if name == "modelDescription.xml":
            return re.sub(pattern.encode(), repl.encode(), data, count=1)
        return None
    return transform


# --------------------------------------------------------------------------- the cases
# (id, exit code, message pattern, builder(ctx) -> arguments after "run")
ORCH_CASES = [
    # ---- SSP archive / SSD
    ("ssp-not-a-zip", SSP_ERR, r"garbage\.ssp: not a readable zip archive",
     lambda c: [c.csv("garbage.ssp", "this is not a zip"), "--step", "0.1"]),
    ("ssp-missing-ssd", SSP_ERR, r"nossd\.ssp: SystemStructure\.ssd missing at the root of the "
                                 r"archive",
     lambda c: [patch_zip(c.good(), c.tmp / "nossd.ssp", drop=["SystemStructure.ssd"]),
                "--step", "0.1"]),
    ("ssd-not-well-formed", SSP_ERR, r"bad\.ssp!SystemStructure\.ssd line \d+: malformed XML: "
                                     r"mismatched tag",
     lambda c: [c.broken_ssd("</ssd:Elements>", "</ssd:Elementz>"), "--step", "0.1"]),
    ("ssd-schema-invalid", SSP_ERR, r"bad\.ssp!SystemStructure\.ssd line \d+: not valid against "
                                    r"the SSP 1\.0 schema: .*Frobnicator",
     lambda c: [c.broken_ssd("<ssd:Elements>", "<ssd:Frobnicator/><ssd:Elements>"),
                "--step", "0.1"]),
    ("ssd-bad-number", SSP_ERR, r"bad\.ssp!SystemStructure\.ssd line \d+: .*stopTime.*'two'",
     lambda c: [c.broken_ssd('stopTime="2.0"', 'stopTime="two"'), "--step", "0.1"]),
    ("connection-unknown-component", CONN,
     r"bad\.ssp!SystemStructure\.ssd line \d+: end element 'Nope' is not a component "
     r"\(in Connection 'A\.x -> Nope\.x_p'\)",
     lambda c: [c.broken_ssd('endElement="B" endConnector="x_p"',
                             'endElement="Nope" endConnector="x_p"'), "--step", "0.1"]),
    ("connection-unknown-connector", CONN,
     r"bad\.ssp!SystemStructure\.ssd line \d+: end connector 'x_q' is not declared on "
     r"component 'B'",
     lambda c: [c.broken_ssd('endElement="B" endConnector="x_p"',
                             'endElement="B" endConnector="x_q"'), "--step", "0.1"]),
    ("connection-type-mismatch", CONN, r"sys\.ssp!SystemStructure\.ssd line \d+: type mismatch: "
                                       r"Real -> Integer \(in Connection 'A\.x -> G\.n_in'\)$",
     lambda c: [c.gain_ssp([("A", "x", "G", "n_in")]), "--step", "0.1"]),
    ("connection-end-is-output", CONN, r"end 'G\.y' has causality 'output', must be input",
     lambda c: [c.gain_ssp([("A", "x", "G", "y")]), "--step", "0.1"]),
    ("connection-start-is-input", CONN, r"start 'A\.x_p' has causality 'input', must be output",
     lambda c: [c.gain_ssp([("A", "x_p", "G", "u")]), "--step", "0.1"]),
    ("connection-unit-mismatch", CONN, r"unit mismatch 'm/s' -> 'm' without a unit conversion "
                                       r".*\(in Connection 'A\.v -> G\.u'\)",
     lambda c: [c.gain_ssp([("A", "v", "G", "u")]), "--step", "0.1"]),
    ("connector-kind-vs-causality", CONN, r"connector kind 'output' differs from FMU causality "
                                          r"'input' \(in Connector 'G\.u'\)",
     lambda c: [c.gain_ssp([], g_connectors=[connector("u", "output", unit="m")]),
                "--step", "0.1"]),
    ("connector-unit-vs-fmu", CONN, r"connector unit 'mm' differs from FMU variable unit 'm' "
                                    r"\(in Connector 'A\.x'\)",
     lambda c: [c.gain_ssp([], a_connectors=[connector("x", "output", unit="mm")]),
                "--step", "0.1"]),
    ("connector-not-in-fmu", CONN, r"connector 'zz' of component 'G' has no variable in the FMU",
     lambda c: [c.gain_ssp([], g_connectors=[connector("zz", "input", unit="m")]),
                "--step", "0.1"]),
    ("two-sources-one-input", CONN, r"input 'G\.u' is driven by two sources: 'A\.x' and 'A\.F_c'",
     lambda c: [c.gain_ssp([("A", "x", "G", "u"), ("A", "F_c", "G", "u")]), "--step", "0.1"]),
    ("ssv-unknown-variable", PARAM, r"osc\.ssp!resources/base\.ssv line \d+: unknown variable "
                                    r"'nonsense' in component 'B'",
     lambda c: [oscillator_ssp(c.tmp / "osc", c.fmus, params={"B.nonsense": 1.0}),
                "--step", "0.1"]),
    ("ssv-unknown-component", PARAM, r"base\.ssv line \d+: unknown component 'Q'",
     lambda c: [oscillator_ssp(c.tmp / "osc", c.fmus, params={"Q.m": 1.0}), "--step", "0.1"]),
    ("ssv-ill-typed-value", PARAM, r"osc\.ssp!resources/base\.ssv line \d+: value 'heavy' is "
                                   r"not a valid Real for 'A\.m'",
     lambda c: [oscillator_ssp(c.tmp / "osc", c.fmus, params={"A.m": "heavy"}),
                "--step", "0.1"]),
    ("ssv-schema-invalid", SSP_ERR, r"bad\.ssp!resources/base\.ssv line \d+: not valid against "
                                    r"the SSP 1\.0 schema: .*'four' is not a valid value",
     lambda c: [c.broken_ssd('value="4.0"', 'value="four"', member="resources/base.ssv"),
                "--step", "0.1"]),
    ("ssv-not-well-formed", SSP_ERR, r"bad\.ssp!resources/base\.ssv line \d+: malformed XML",
     lambda c: [c.broken_ssd("</ssv:Parameters>", "", member="resources/base.ssv"),
                "--step", "0.1"]),
    ("ssv-missing", SSP_ERR, r"bad\.ssp!SystemStructure\.ssd line \d+: resource "
                             r"'resources/nothere\.ssv' not found",
     lambda c: [c.broken_ssd('source="resources/base.ssv"', 'source="resources/nothere.ssv"'),
                "--step", "0.1"]),
    ("fmu-resource-missing", SSP_ERR, r"FMU resource 'resources/gone\.fmu' of component 'A' not "
                                      r"found",
     lambda c: [c.broken_ssd('source="resources/OrchtestOscillator.fmu"',
                             'source="resources/gone.fmu"'), "--step", "0.1"]),
    ("fmu-resource-unreadable", FMU, r"f\.ssp!resources/reltest_fault\.fmu: FMU is not a "
                                     r"readable zip archive",
     lambda c: [c.fmu_system(c.csv("reltest_fault.fmu", "garbage")), "--step", "0.1"]),
    # ---- FMUs
    ("fmu-fmi-3", FMU, r"reltest_fault\.fmu!modelDescription\.xml: fmiVersion is '3\.0' but "
                       r"there is no instantiationToken \(an FMI 2\.0 model description",
     lambda c: [c.fmu_system(c.patched_fmu(md_sub(r'fmiVersion="2\.0"', 'fmiVersion="3.0"'))),
                "--step", "0.1"]),
    ("fmu-fmi-1", FMU, r"FMI version '1\.0' is not supported",
     lambda c: [c.fmu_system(c.patched_fmu(md_sub(r'fmiVersion="2\.0"', 'fmiVersion="1.0"'))),
                "--step", "0.1"]),
    ("fmu-no-interface", FMU, r"FMU declares neither <CoSimulation> nor <ModelExchange> "
                              r"\[component 'F'\]",
     lambda c: [c.fmu_system(c.patched_fmu(md_sub(r"<CoSimulation[^>]*/>", ""))),
                "--step", "0.1"]),
    ("fmu-no-binary-for-platform", FMU,
     r"no binary for this platform: binaries/linux64/reltest_fault\.so is missing \(binaries "
     r"for: darwin64; C sources are included",
     lambda c: [c.fmu_system(c.patched_fmu(
         drop=[r"binaries/linux64/.*"],
         add=[("binaries/darwin64/reltest_fault.dylib", b"\0")])), "--step", "0.1"]),
    ("fmu-guid-mismatch", FMU, r"component 'F': fmi2Instantiate failed: GUID mismatch: this "
                               r"binary is \{3c1e7b52",
     lambda c: [c.fmu_system(c.patched_fmu(md_sub(r'guid="\{3c1e7b52', 'guid="{00000000'))),
                "--step", "0.1"]),
    ("fmu-no-model-description", FMU, r"FMU has no modelDescription\.xml",
     lambda c: [c.fmu_system(c.patched_fmu(drop=["modelDescription.xml"])), "--step", "0.1"]),
    ("fmu-malformed-model-description", FMU,
     r"reltest_fault\.fmu!modelDescription\.xml: malformed XML",
     lambda c: [c.fmu_system(c.patched_fmu(md_sub(r"</fmiModelDescription>", ""))),
                "--step", "0.1"]),
    # ---- command line
    ("cli-unknown-parameter-set", PARAM, r"parameter set 'heavy' not found \(available: base\)",
     lambda c: [c.good(), "--step", "0.1", "--parameter-set", "heavy"]),
    ("cli-set-malformed", PARAM, r"override 'A\.m' is not of the form Component\.variable=value",
     lambda c: [c.good(), "--step", "0.1", "--set", "A.m"]),
    ("cli-set-bad-value", PARAM, r"value 'abc' is not a valid Real for 'A\.m'",
     lambda c: [c.good(), "--step", "0.1", "--set", "A.m=abc"]),
    ("cli-set-nan", PARAM, r"nan is not a valid value for 'A\.m' .*must be finite",
     lambda c: [c.good(), "--step", "0.1", "--set", "A.m=nan"]),
    ("cli-set-unknown-variable", PARAM, r"unknown variable 'zz' in component 'A'",
     lambda c: [c.good(), "--step", "0.1", "--set", "A.zz=1"]),
    ("cli-set-unknown-component", PARAM, r"unknown component 'Q' \(in 'Q\.m'\)",
     lambda c: [c.good(), "--step", "0.1", "--set", "Q.m=1"]),
    ("cli-set-output", PARAM, r"'A\.x' \(causality=output, variability=continuous\) cannot be set",
     lambda c: [c.good(), "--step", "0.1", "--set", "A.x=1"]),
    ("cli-step-zero", SIM, r"step must be a positive finite number, not 0\.0",
     lambda c: [c.good(), "--step", "0"]),
    ("cli-step-negative", SIM, r"step must be a positive finite number, not -0\.1",
     lambda c: [c.good(), "--step", "-0.1"]),
    ("cli-step-not-dividing", SIM, r"\(stop - start\) = 2\.0 is not a whole number of steps of "
                                   r"0\.3",
     lambda c: [c.good(), "--step", "0.3"]),
    ("cli-stop-before-start", SIM, r"stop time 0\.5 must be finite and > start time 1\.0",
     lambda c: [c.good(), "--step", "0.1", "--start-time", "1", "--stop-time", "0.5"]),
    ("cli-no-stop-time", SIM, r"no stop time: give stop_time or a DefaultExperiment",
     lambda c: [c.broken_ssd('<ssd:DefaultExperiment startTime="0.0" stopTime="2.0"/>', ""),
                "--step", "0.1"]),
    ("cli-out-is-a-file", OUT, r"out\.txt: output folder is an existing file",
     lambda c: [c.good(), "--step", "0.1", "--out", c.csv("out.txt", "")]),
    ("cli-out-unwritable", OUT, r"output folder cannot be written: Not a directory",
     lambda c: [c.good(), "--step", "0.1", "--out", c.csv("plain", "") / "run"]),
    ("cli-input-missing-column", SSP_ERR, r"f\.csv: input table has no column 'force' "
                                          r"\(header: time, F\)",
     lambda c: [c.good(), "--step", "0.1", "--input",
                f"B.F_ext={c.csv('f.csv', 'time,F' + chr(10) + '0,1' + chr(10))}:force"]),
    ("cli-input-no-value-column", SSP_ERR, r"f\.csv: input table has no second \(value\) "
                                           r"column \(header: time\)",
     lambda c: [c.good(), "--step", "0.1", "--input",
                f"B.F_ext={c.csv('f.csv', 'time' + chr(10) + '0' + chr(10))}"]),
    ("cli-input-non-monotonic", SSP_ERR, r"f\.csv: row 4, column 'time': 0\.5 < previous 1 "
                                         r"\(time must be non-decreasing\)",
     lambda c: [c.good(), "--step", "0.1", "--input",
                f"B.F_ext={c.csv('f.csv', chr(10).join(['time,F', '0,0', '1,1', '0.5,2']))}"]),
    ("cli-input-nan", SSP_ERR, r"f\.csv: row 3, column 'F': 'nan' is not finite",
     lambda c: [c.good(), "--step", "0.1", "--input",
                f"B.F_ext={c.csv('f.csv', chr(10).join(['time,F', '0,0', '1,nan']))}"]),
    ("cli-input-not-a-number", SSP_ERR, r"f\.csv: row 2, column 'F': 'x' is not a number",
     lambda c: [c.good(), "--step", "0.1", "--input",
                f"B.F_ext={c.csv('f.csv', chr(10).join(['time,F', '0,x']))}"]),
    ("cli-input-connected", CONN, r"input 'A\.F_ext' is driven by a connection and by an input "
                                  r"manipulator",
     lambda c: [c.good(), "--step", "0.1", "--input",
                f"A.F_ext={c.csv('f.csv', chr(10).join(['time,F', '0,0']))}"]),
    ("cli-input-malformed", USAGE, r"--input 'B\.F_ext' is not C\.V=FILE\.csv\[:column\]",
     lambda c: [c.good(), "--step", "0.1", "--input", "B.F_ext"]),
    ("cli-record-unknown", PARAM, r"unknown variable 'nope' in component 'A'",
     lambda c: [c.good(), "--step", "0.1", "--record", "A.nope"]),
    ("cli-step-not-a-number", USAGE, r"argument --step: invalid float value: 'abc'",
     lambda c: [c.good(), "--step", "abc"]),
    ("cli-extrapolation-out-of-range", USAGE, r"argument --extrapolation: invalid choice: 5",
     lambda c: [c.good(), "--step", "0.1", "--extrapolation", "5"]),
    ("cli-unknown-algorithm", USAGE, r"argument --algorithm: invalid choice: 'euler'",
     lambda c: [c.good(), "--step", "0.1", "--algorithm", "euler"]),
    ("cli-missing-step", USAGE, r"--step is required", lambda c: [c.good()]),
    ("cli-ssp-not-found", SSP_ERR, r"nothing\.ssp: SSP not found",
     lambda c: [c.tmp / "nothing.ssp", "--step", "0.1"]),
]

# Newt physics through `newt-cosim run`: out-of-range parameters and bad road/torque CSV
# tables reach the FMUs as parameters and are refused at initialisation with their reason.
T = "TorqueProfile.table_file="
R = "RoadProfile.kind=table"
NEWT_CASES = [
    ("newt-m_v-negative", ["QuarterCar.m_v=-1"],
     r"component 'QuarterCar' failed to initialise: parameter 'm_v' = -1\.0 kg is invalid: "
     r"must be > 0"),
    ("newt-m_u-zero", ["QuarterCar.m_u=0"], r"'QuarterCar' .*parameter 'm_u' = 0\.0 kg"),
    ("newt-k_w-zero", ["QuarterCar.k_w=0"], r"'QuarterCar' .*parameter 'k_w' = 0\.0 N/m"),
    ("newt-k_t-negative", ["QuarterCar.k_t=-300000"], r"parameter 'k_t' = -300000\.0 N/m"),
    ("newt-c_w-negative", ["QuarterCar.c_w=-1"], r"parameter 'c_w' = -1\.0 N\.s/m is invalid: "
                                                 r"must be >= 0"),
    ("newt-cog-outside-wheelbase", ["RigidLongitudinal.x_g=5"],
     r"parameter 'x_g' = 5\.0 m is invalid: must lie strictly between 0 and the wheelbase"),
    ("newt-v0-negative", ["RigidLongitudinal.v0=-5"], r"parameter 'v0' = -5\.0 m/s is invalid"),
    ("newt-brake-ratio-above-one", ["FrontKinematics.BR_front=2"],
     r"parameter 'BR_front' = 2\.0 is invalid: must lie in \[0, 1\]"),
    ("newt-time-scale-zero", ["TorqueProfile.time_scale=0"],
     r"'TorqueProfile' .*parameter 'time_scale' = 0\.0 is invalid: must be > 0"),
    ("newt-mass-zero", ["RigidLongitudinal.m=0"],
     r"'RigidLongitudinal' failed to initialise: parameter 'm' = 0\.0 kg is invalid"),
    ("newt-r_t-zero", ["RigidLongitudinal.r_t=0"],
     r"'RigidLongitudinal' failed to initialise: parameter 'r_t' = 0\.0 m is invalid: must be "
     r"> 0"),
    ("newt-r_t-negative", ["RigidLongitudinal.r_t=-0.3"], r"parameter 'r_t' = -0\.3 m"),
    ("newt-wheelbase-zero", ["RigidLongitudinal.b=0"], r"parameter 'b' = 0\.0 m"),
    ("newt-linkage-cannot-close", ["FrontKinematics.L2=0.01"],
     r"'FrontKinematics' failed to initialise: linkage cannot close at wheel_travel = "
     r"[-+]0\.0500 m: \|AC\| = [\d.]+ m > L2 \+ L3"),
    ("newt-travel-too-large", ["FrontKinematics.travel=0.4"],
     r"'FrontKinematics' failed to initialise: .*linkage cannot close"),
    ("newt-torque-csv-missing-column", [T + "{tmp}/t.csv"],
     r"'TorqueProfile' failed to initialise: parameter 'table_file' = '.*/t\.csv' is invalid: "
     r"has no column 'T_r' \(header: time, T_f\)", "time,T_f\n0,1\n1,2\n"),
    ("newt-torque-csv-non-monotonic", [T + "{tmp}/t.csv"],
     r"'.*/t\.csv' is invalid: row 4, column 'time': 1 is not greater than the previous 2",
     "time,T_f,T_r\n0,1,1\n2,1,1\n1,2,2\n"),
    ("newt-torque-csv-nan", [T + "{tmp}/t.csv"],
     r"'.*/t\.csv' is invalid: row 3, column 'T_f': 'nan' is not finite",
     "time,T_f,T_r\n0,1,1\n1,nan,2\n"),
    ("newt-torque-csv-not-found", [T + "{tmp}/none.csv"],
     r"'TorqueProfile' .*'table_file' = '.*/none\.csv' is invalid: file not found"),
    ("newt-road-csv-missing-column", [R, "RoadProfile.table_file={tmp}/t.csv"],
     r"'RoadProfile' failed to initialise: parameter 'table_file' = '.*/t\.csv' is invalid: "
     r"has no column 'y_g' \(header: x, z\)", "x,z\n0,0\n1,0\n"),
    ("newt-road-csv-non-monotonic-x", [R, "RoadProfile.table_file={tmp}/t.csv"],
     r"'.*/t\.csv' is invalid: row 4: x = 1 is not greater than the previous x = 2",
     "x,y_g\n0,0\n2,0\n1,0\n"),
    ("newt-road-csv-nan", [R, "RoadProfile.table_file={tmp}/t.csv"],
     r"'.*/t\.csv' is invalid: row 3, column 'y_g': 'inf' is not finite", "x,y_g\n0,0\n1,inf\n"),
    ("newt-road-unknown-kind", ["RoadProfile.kind=moon"],
     r"'RoadProfile' .*parameter 'kind' = 'moon' is invalid: must be one of flat"),
]


@pytest.fixture
def ctx(tmp_path, fmus, rel_fault_fmu):
    return Ctx(tmp_path, fmus, rel_fault_fmu)


def check_one_line(code, err, expected_code, pattern):
    lines = err.strip().splitlines()
    assert code == expected_code, err
    assert len(lines) == 1 and lines[0].startswith("error["), err
    assert re.search(pattern, lines[0]), lines[0]
    assert "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize("build, code, pattern", [pytest.param(b, c, p, id=i)
                                                  for i, c, p, b in ORCH_CASES])
def test_bad_input_refused_before_simulating(ctx, private_tmp, build, code, pattern):
    args = [str(a) for a in build(ctx)]
    out = ctx.tmp / "run"
    if "--out" not in args:
        args += ["--out", str(out)]
    rc, _, err = run_cli(orch_cli.main, ["run", *args, "--quiet"])
    check_one_line(rc, err, code, pattern)
    manifest = out / "manifest.json"
    if manifest.exists():   # only for failures at instantiation: nothing was stepped
        m = json.loads(manifest.read_text())
        assert m["status"] == "failed" and m["steps_completed"] == 0
        assert (out / "results.csv").read_text().count("\n") == 1   # header only
    # every temporary extraction folder (SSP and FMUs) was removed
    assert list(private_tmp.iterdir()) == []


@pytest.mark.parametrize("case", NEWT_CASES, ids=[c[0] for c in NEWT_CASES])
def test_newt_physics_and_tables_refused_at_initialisation(rel_newt_ssp, tmp_path, private_tmp,
                                                           case):
    from newt_cosim import run
    _, sets, pattern, *table = case
    if table:
        (tmp_path / "t.csv").write_text(table[0])
    argv = ["run", str(rel_newt_ssp), "--stop-time", "0.1", "--out", str(tmp_path / "run"),
            "--quiet"]
    for s in sets:
        argv += ["--set", s.format(tmp=tmp_path)]
    rc, _, err = run_cli(run.main, argv)
    check_one_line(rc, err, INIT, pattern)
    m = json.loads((tmp_path / "run" / "manifest.json").read_text())
    assert m["status"] == "failed" and m["steps_completed"] == 0
    assert m["failure"]["type"] == "InitialisationError" and m["failure"]["time"] == 0.0
    comp = m["failure"]["component"]
    assert any("invalid" in line or "cannot close" in line for line in m["fmu_log"][comp])
    assert not (tmp_path / "run" / "summary.txt").exists()    # no plots from a failed run
    assert list(private_tmp.iterdir()) == []


def test_newt_ssd_message_names_archive_member_and_line(rel_newt_ssp, tmp_path):
    """The known gap: an SSD error in a .ssp names 'archive!SystemStructure.ssd line N', not the
    deleted temporary extraction path."""
    bad = patch_zip(rel_newt_ssp, tmp_path / "NewtFrontSuspension.ssp", lambda n, d: d.replace(
        b'endElement="QuarterCar" endConnector="F_v"', b'endElement="QuarterCar" '
        b'endConnector="F_vertical"') if n == "SystemStructure.ssd" else None)
    import zipfile
    text = zipfile.ZipFile(bad).read("SystemStructure.ssd").decode()
    line = next(i for i, t in enumerate(text.splitlines(), 1) if 'endConnector="F_vertical"' in t)
    from orchestrator import ConnectionError_, simulate
    with pytest.raises(ConnectionError_) as ei:
        simulate(bad, stop_time=0.1, step=1e-3, progress=False)
    msg = str(ei.value)
    assert msg.startswith(f"{bad}!SystemStructure.ssd line {line}: end connector 'F_vertical' is "
                          "not declared on component 'QuarterCar'")
    assert "orchestrator_ssp_" not in msg and ei.value.line == line
    assert ei.value.result is None        # refused before anything was instantiated


def test_cli_processes_exit_codes_and_single_line(ctx, rel_newt_ssp, tmp_path):
    """Real processes, both CLIs: the exit status and nothing on stderr but the one line."""
    good = ctx.good()
    cases = [
        ([PY, "-m", "orchestrator", "run", good, "--step", "0.3"], SIM, r"not a whole number"),
        ([PY, "-m", "orchestrator", "run", good, "--step", "0.1", "--set", "A.m"], PARAM,
         r"not of the form"),
        ([PY, "-m", "orchestrator", "run", good, "--step", "x"], USAGE, r"invalid float value"),
        ([PY, "-m", "orchestrator", "check", ctx.gain_ssp([("A", "x", "G", "y")])], CONN,
         r"must be input"),
        ([PY, "-m", "newt_cosim.run", "run", rel_newt_ssp, "--stop-time", "0.1", "--set",
          "RigidLongitudinal.r_t=0", "--out", tmp_path / "n1"], INIT, r"'r_t' = 0\.0 m"),
        ([PY, "-m", "newt_cosim", "run", rel_newt_ssp, "--step", "0", "--out",
          tmp_path / "n2"], SIM, r"step must be a positive"),
        ([PY, "-m", "newt_cosim", "run", rel_newt_ssp, "--parameter-set", "nope",
          "--out", tmp_path / "n3"], PARAM,
         r"parameter set 'nope' not found \(available: baseline, temporary-geometry\)"),
        ([PY, "-m", "newt_cosim", "run", "--stop-time", "soon"], USAGE,
         r"argument --stop-time: invalid float value: 'soon'"),
    ]
    for argv, code, pattern in cases:
        p = subprocess.run([str(a) for a in argv], capture_output=True, text=True, timeout=120)
        check_one_line(p.returncode, p.stderr, code, pattern)
