"""``newt-cosim run`` of a system whose FMU ends the simulation (FMI 2.0 fmi2Terminated): exit
0, the results written and the summary saying who ended the run and when."""
import json

from c_fmus.conftest_helpers import cs_fmus  # noqa: F401 (fixture)
from newt_cosim.cli import main as newt_main
from orch_testlib import write_ssp


def test_newt_run_says_which_fmu_ended_the_run(cs_fmus, tmp_path, capsys):
    ssp = write_ssp(tmp_path / "ends", [("Ramp", "fmi2_terminate", [], "")], [], fmus=cs_fmus)
    out = tmp_path / "run"
    code = newt_main(["run", str(ssp), "--step", "0.01", "--stop-time", "1", "--out", str(out)])
    assert code == 0
    printed = capsys.readouterr().out
    assert "component 'Ramp' asked to end the simulation at t=0.5 s" in printed
    assert "ended at t=0.49 s by component 'Ramp'" in printed
    summary = (out / "summary.txt").read_text()
    assert "The run ended at t=0.49 s: component 'Ramp' asked to end the simulation at t=0.5 s" \
        in summary
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "ok" and manifest["ended_by"]["component"] == "Ramp"
    assert (out / "results.csv").read_text().count("\n") == 50 + 1    # t = 0 .. 0.49, header
