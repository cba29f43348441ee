"""The FMI 2.0 co-simulation state machine of the native layer, call x state, on the LayerProbe
test model (in a subprocess: a crash fails the test, not the session)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from layer_util import ALLOWED, ERROR, OK, STATES, UNSUPPORTED

from child_process import run_script

HERE = Path(__file__).resolve().parent


@pytest.fixture(scope="module")
def table(probe_dir):
    run = run_script(HERE / "layer_util.py", "table", probe_dir, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    rows = json.loads(run.stdout)
    assert len(rows) == len(ALLOWED) * len(STATES)
    return rows


def test_allowed_calls_succeed(table):
    for row in table:
        if row["state"] in ALLOWED[row["call"]] and row["call"] not in UNSUPPORTED:
            assert row["status"] == OK, row


def test_calls_in_a_state_the_standard_forbids_are_errors_naming_call_and_state(table):
    for row in table:
        if row["state"] in ALLOWED[row["call"]]:
            continue
        assert row["status"] == ERROR, row
        what = f"{row['call']} is not allowed in state {row['state']}"
        assert any(what in m for m in row["messages"]), row
        assert row["then_enter"] == ERROR, row  # the instance is in the error state


def test_unsupported_functions_are_errors_saying_so(table):
    for row in table:
        if row["call"] in UNSUPPORTED and row["state"] in ALLOWED[row["call"]]:
            assert row["status"] == ERROR, row
            assert any("is not supported" in m for m in row["messages"]), row
            assert row["then_enter"] == ERROR, row


def test_every_cell_was_run(table):
    cells = {(r["call"], r["state"]) for r in table}
    assert cells == {(c, s) for c in ALLOWED for s in STATES}
