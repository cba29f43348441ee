"""A study from spec to table: plan the keyed runs, dispatch the missing ones, write the table."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

from .application import load_application, resolve_system
from .dispatch import run_tasks
from .errors import StudyError
from .keys import run_inputs, run_key
from .sampling import sample
from .select import select_run
from .spec import Study
from .table import (
    STATUS_FAILED,
    STATUS_OK,
    describe_columns,
    from_journal,
    journal_line,
    read_journal,
    table_columns,
    write_table,
)


@dataclasses.dataclass
class StudyResult:
    """Outcome of :func:`run_study`: ``rows`` in spec order, how many ran/were skipped, paths."""

    study: Study
    rows: list
    executed: int
    skipped: int
    out_dir: Path
    csv: Path
    parquet: Path
    timing: dict
    plots: list = dataclasses.field(default_factory=list)
    selection: dict | None = None      # select_run() when the spec has [select]

    @property
    def failed(self) -> list:
        return [r for r in self.rows if r["status"] != STATUS_OK]


def plan_runs(study: Study, out_dir=None, keep_runs: bool = False) -> list[dict]:
    """The tasks of a study (one per sample), keyed; checks the spec against the application."""
    from orchestrator.archive import sha256_file

    app = load_application(study.application)
    app.check(study)
    system = resolve_system(study, app)
    sha = sha256_file(system) if system.is_file() else hashlib.sha256(
        str(system.resolve()).encode()).hexdigest()
    pset = study.parameter_set
    pset_sha = sha256_file(pset) if pset and Path(pset).is_file() else None
    tasks, seen = [], {}
    for i, params in enumerate(sample(study)):
        run = {"parameter_set": pset, "scenario": study.scenario, "pre": study.pre,
               "pre_options": study.pre_options, "simulation": study.simulation,
               "fixed": study.fixed, "params": params}
        key = run_key(run_inputs(study, params, sha, pset_sha))
        if key in seen:
            raise StudyError(f"runs {seen[key]} and {i} have identical inputs {params}", study.path,
                             "parameters")
        seen[key] = i
        tasks.append({"application": study.application, "system": str(system),
                      "system_sha256": sha, "run": run, "kpis": list(study.kpis), "key": key,
                      "index": i,
                      "run_dir": (str(Path(out_dir) / "runs" / key)
                                  if keep_runs and out_dir else None)})
    return tasks


def run_study(study: Study, out_dir, scheduler: str | None = None, max_workers: int | None = None,
              keep_runs: bool = False, serial: bool = False, retry_failed: bool = False,
              progress: bool = True, plots: bool = True, client=None,
              connect_timeout: float = 30.0, batch_size: int | None = None) -> StudyResult:
    """Run (or resume) a study into ``out_dir``; see the module docstring for the layout.
    ``batch_size``: runs per Dask task (default: :func:`~.dispatch.auto_batch_size`)."""
    out_dir = Path(out_dir)
    tasks = plan_runs(study, out_dir, keep_runs)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "study.json").write_text(json.dumps(
        {"study": study.as_dict(), "runs": [{"run": t["index"], "key": t["key"],
                                             "params": t["run"]["params"]} for t in tasks]},
        indent=2, sort_keys=True, default=str))
    journal = out_dir / "runs.jsonl"
    done = read_journal(journal)

    def finished(task):
        row = done.get(task["key"])
        if row is None or not all(k in row for k in task["kpis"]):
            return False
        if (keep_runs and row["status"] == STATUS_OK
                and not (out_dir / "runs" / task["key"]).is_dir()):
            return False
        return row["status"] == STATUS_OK or (row["status"] == STATUS_FAILED and not retry_failed)

    todo = [t for t in tasks if not finished(t)]
    with open(journal, "a") as fh:
        def on_result(row):
            done[row["key"]] = json.loads(journal_line(row))
            fh.write(journal_line(row) + "\n")
            fh.flush()

        timing = run_tasks(todo, on_result, scheduler=scheduler, max_workers=max_workers,
                           serial=serial, client=client, progress=progress,
                           connect_timeout=connect_timeout, batch_size=batch_size,
                           crash_dir=str((out_dir / ".crashes").resolve())) if todo else {}
    rows = []
    for t in tasks:
        r = from_journal(done[t["key"]], t["kpis"])
        r["run"] = t["index"]
        rows.append(r)
    columns = describe_columns(study, table_columns(study, rows))
    csv_path, pq_path = write_table(study, rows, out_dir, columns)
    res = StudyResult(study, rows, len(todo), len(tasks) - len(todo), out_dir, csv_path, pq_path,
                      timing)
    if study.select:
        res.selection = select_run(study, rows)
        res.selection["unit"] = columns.get(res.selection["objective"], {}).get("unit", "")
        (out_dir / "selection.json").write_text(json.dumps(res.selection, indent=2, default=str))
    if plots:
        from . import plots as study_plots

        units = {k: v["unit"] for k, v in columns.items() if v["unit"]}
        res.plots = study_plots.plot_study(study, rows, out_dir / "plots", units=units)
    return res
