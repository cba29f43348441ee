"""results.mat written without scipy: the same bytes as scipy.io.savemat (an independent
writer) apart from the header's creation time, and read back by scipy.io.loadmat."""

import numpy as np
import pytest
from scipy.io import loadmat, savemat

from orchestrator.observers import matlab_names, write_mat

NAMES = [["QuarterCar.y_v", "QuarterCar.wheel_travel"],
         ["a", "b.c", "Kø.pos", "1x", "a_b_c_d_e"],
         ["x" * 80, "x" * 80 + ".y", "variable_names", "matlab_names", "time"]]


def scipy_reference(path, time, names, data):
    mnames = matlab_names(names)
    content = {"time": np.asarray(time)}
    for j, m in enumerate(mnames):
        content[m] = data[:, j]
    content["variable_names"] = np.array(list(names), dtype=object)
    content["matlab_names"] = np.array(mnames, dtype=object)
    savemat(str(path), content, oned_as="column")


@pytest.mark.parametrize("names", NAMES)
@pytest.mark.parametrize("rows", [0, 1, 7, 1001])
def test_same_bytes_as_scipy_and_read_back(tmp_path, names, rows):
    rng = np.random.default_rng(rows + len(names))
    time = np.arange(rows) * 1e-3
    data = rng.standard_normal((rows, len(names))) * 10.0 ** rng.integers(-300, 300, len(names))
    if rows:
        data[0, 0] = np.nan
        data[-1, -1] = -np.inf
    ours, ref = tmp_path / "ours.mat", tmp_path / "ref.mat"
    write_mat(ours, time, names, data)
    scipy_reference(ref, time, names, data)
    a, b = ours.read_bytes(), ref.read_bytes()
    assert len(a) == len(b)
    assert a[:19] == b[:19] == b"MATLAB 5.0 MAT-file"
    assert a[116:] == b[116:]

    mat = loadmat(ours)
    mnames = matlab_names(names)
    assert len(set(mnames)) == len(names) and not {"time", "variable_names",
                                                   "matlab_names"} & set(mnames)
    assert mat["time"].shape == ((rows, 1) if rows else (0, 0))
    np.testing.assert_array_equal(mat["time"].reshape(-1), time)
    for j, m in enumerate(mnames):
        np.testing.assert_array_equal(mat[m].reshape(-1), data[:, j])
    assert [c[0] for c in mat["variable_names"][:, 0]] == names
    assert [c[0] for c in mat["matlab_names"][:, 0]] == mnames
