"""Invalid parameters: the native twin ends initialisation with fmi2Error and logs the PythonFMU
twin's message word for word (parameter, value, unit, rule), TorqueProfile as the subject:
scales, file names and every kind of broken CSV table."""

from __future__ import annotations

import re

import pytest
from layer_util import ERROR, OK, extract, init_messages

BAD_CSV = {
    "no column": "time,T_f\n0,1\n",
    "header only": "time,T_f,T_r\n",
    "empty file": "",
    "blank first line": "\ntime,T_f,T_r\n0,1,2\n",
    "not a number": "time,T_f,T_r\n0,1,2\n1,abc,3\n",
    "short row": "time,T_f,T_r\n0,1,2\n1,2\n",
    "nan": "time,T_f,T_r\n0,nan,2\n",
    "overflowing text": "time,T_f,T_r\n0,1e999,2\n",
    "not increasing": "time,T_f,T_r\n0,1,2\n2,1,2\n\n\n1,1,2\n",  # blank lines are not rows
    "equal times": "time,T_f,T_r\n0,1,2\n0.0,1,2\n",
    "double underscore": "time,T_f,T_r\n1__0,1,2\n",
    "trailing underscore": "time,T_f,T_r\n10_,1,2\n",
    "hex": "time,T_f,T_r\n0x10,1,2\n",
    "lone dot": "time,T_f,T_r\n.,1,2\n",
    "quote in text": "time,T_f,T_r\n\"it's\",1,2\n",
    "NUL": "time,T_f,T_r\n0,1\x00,2\n",
    "header with spaces": " time , T_f ,T_x\n0,1,2\n",
}
GOOD_CSV = {
    "quoted": 'time,"T_f",T_r\n"0","1.5",2\n1,"2,",3\n'.replace('"2,"', '"2"'),
    "underscores": "time,T_f,T_r\n0,1_000.5,2\n1_0,3,4e1_0\n",
    "whitespace and CRLF": "time , T_f,T_r\r\n 0 ,\t1.5 ,2\r\n\r\n1,2,3\r\n",
    "extra columns": "x,time,T_f,note,T_r\n9,0,1,a,2\n9,1,2,b,3\n",
    "no newline at end": "time,T_f,T_r\n0,1,2\n1,3,4",
    "infinity words": "time,T_f,T_r\n0,1,2\n1,+3.,-.5E+1\n",
}
SCALES = [
    {"time_scale": -1.0}, {"time_scale": 0.0}, {"time_scale": float("nan")},
    {"time_scale": float("inf")}, {"torque_scale": float("nan")},
    {"torque_scale": float("-inf")},
    {"time_scale": 1e308},       # table times overflow: np.float64(inf) s
    {"time_scale": 5e-324},      # table times collapse: not strictly increasing
    {"torque_scale": 1e306},     # torques overflow: np.float64(inf) N.m
    {"table_file": ""}, {"table_file": "nope.csv"}, {"table_file": "/nonexistent/x.csv"},
    # printf conversions in the text: both layers pass it to the logger with '%' doubled, so
    # a host that formats it (FMPy's logger proxy does) shows the name as it is
    {"table_file": "/nonexistent/100%s_%n.csv"},
]


@pytest.fixture(scope="module")
def twins(native_fmus, python_fmus, tmp_path_factory):
    root = tmp_path_factory.mktemp("tp_twins")
    return (extract(native_fmus["TorqueProfile"], root / "native"),
            extract(python_fmus["TorqueProfile"], root / "python"))


def _failure(messages, fmu_dir):
    """The initialisation error text (resources folder replaced), and the exit status."""
    res = str(fmu_dir / "resources")
    texts = [t for _, t in messages if "initialisation failed" in t]
    return [re.sub(re.escape(res) + "/?", "<resources>", t) for t in texts], messages[-1][0]


def _compare(twins, params):
    native, python = twins
    n_texts, n_status = _failure(init_messages(native, params), native)
    p_texts, p_status = _failure(init_messages(python, params), python)
    assert p_status == OK  # PythonFMU cannot return an error from Python: it logs
    assert n_texts == p_texts, params
    assert n_status == (ERROR if p_texts else OK), (params, n_texts)
    return n_texts


@pytest.mark.parametrize("params", SCALES, ids=lambda p: repr(p))
def test_invalid_scale_or_file_name_gives_the_twins_message(twins, params):
    assert _compare(twins, params)


def test_a_percent_in_a_message_reaches_the_logger_doubled(twins):
    """The FMI 2.0 logger's message is a printf format: both layers double every '%' of the
    text (a host that formats it shows the file name as it is; one that does not, FMPy's raw
    callback here, shows '%%')."""
    from fmu_helpers import Slave

    raw = []
    for fmu_dir in twins:
        s = Slave(fmu_dir, "inst")
        try:   # the native twin's exitInitializationMode is an Error (FMPy raises)
            s.init(table_file="/nonexistent/100%s_%n.csv")
        except Exception:  # noqa: BLE001
            pass
        raw.append([m for st, _, m in s.messages if "table_file" in m])
        s.close()
    for texts in raw:   # (the two differ in their resources folders only)
        assert len(texts) == 1 and "= '/nonexistent/100%%s_%%n.csv' is invalid" in texts[0], raw


@pytest.mark.parametrize("name", sorted(BAD_CSV))
def test_broken_table_gives_the_twins_message(twins, tmp_path, name):
    path = tmp_path / "table.csv"
    path.write_bytes(BAD_CSV[name].encode())
    assert _compare(twins, {"table_file": str(path)})


@pytest.mark.parametrize("name", sorted(GOOD_CSV))
def test_unusual_but_valid_tables_are_read_by_both(twins, tmp_path, name):
    path = tmp_path / "table.csv"
    path.write_bytes(GOOD_CSV[name].encode())
    assert _compare(twins, {"table_file": str(path)}) == []


def test_a_folder_is_not_a_table(twins, tmp_path):
    assert _compare(twins, {"table_file": str(tmp_path)})
