"""RoadProfile: the native twin against the PythonFMU twin, output for output.

(a) the default scenario's RoadProfile input x (pothole under the 0.318 m envelope, 30 s at 1 ms);
(b) hypothesis: every kind with random parameters, ISO 8608 classes and seeds, envelope radii,
    random CSV tables (valid or not: an invalid file must fail with the same message), random
    positions and step sizes;
(c) the native twin's FMU state round-trips bitwise.
Plus numpy's default_rng(seed).uniform reproduced bit for bit by fmus_native/lib/newt_pcg64.c.
Agreement: every output within 1e-10 of its signal's range (b2b.TOLERANCE).
"""

from __future__ import annotations

import ctypes
import math
import subprocess
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from b2b import (
    TOLERANCE,
    Agreement,
    Twin,
    default_inputs,
    examples_settings,
    run_pair,
    tiers,
    unzipped,
)
from hypothesis import given
from hypothesis import strategies as st

NAME = "RoadProfile"
ROOT = Path(__file__).resolve().parents[2]
KINDS = ("flat", "bump", "pothole", "washboard", "sine_sweep", "iso8608", "table")


@pytest.fixture(scope="module")
def dirs(native_fmus, python_fmus, tmp_path_factory):
    return (unzipped(native_fmus[NAME], tmp_path_factory),
            unzipped(python_fmus[NAME], tmp_path_factory))


def test_default_scenario(dirs, python_fmus, tmp_path_factory):
    from newt_cosim.scenario import DEFAULT

    run = default_inputs(python_fmus, tmp_path_factory)
    t, x = run["time"], run[f"{NAME}.x"]
    steps = [(float(t[k + 1] - t[k]), {"x": float(x[k])}) for k in range(len(t) - 1)]
    names, rows_py, rows_nat, err = run_pair(dirs, dict(DEFAULT.road), steps)
    assert err is None and len(rows_py) == len(t)
    assert np.ptp(np.asarray(rows_py)[:, names.index("y_g")]) > 0.01  # the pothole is hit
    agree = Agreement(NAME)
    ratios = agree.compare(names, rows_py, rows_nat)
    agree.report("default scenario, 30 s at 1 ms: " + ", ".join(
        f"{k} = {v}" for k, v in DEFAULT.road.items()))
    assert max(ratios.values()) <= TOLERANCE, ratios


# ------------------------------------------------------------------ random roads (hypothesis)

def _csv_text(draw) -> str:
    """A road table: mostly valid, sometimes with the faults read_table_csv names."""
    n = draw(st.integers(1, 40))
    x0 = draw(st.floats(-5.0, 5.0))
    dxs = draw(st.lists(st.floats(0.001, 0.5), min_size=n, max_size=n))
    xs = [float(v) for v in np.cumsum([x0] + dxs[1:])]
    ys = draw(st.lists(st.floats(-0.08, 0.08), min_size=n, max_size=n))
    rows = [f"{a!r},{b!r}" for a, b in zip(xs, ys, strict=True)]
    fault = draw(st.integers(0, 24))
    if fault == 1 and n > 1:
        i = draw(st.integers(1, n - 1))
        rows[i] = f"{xs[i - 1]!r},{ys[i]!r}"        # x not increasing
    elif fault == 2:
        rows[draw(st.integers(0, n - 1))] = "0.5,abc"  # not a number
    elif fault == 3:
        rows[draw(st.integers(0, n - 1))] = "nan,0"    # not finite
    elif fault == 4:
        rows = []                                      # no data rows
    header = draw(st.sampled_from(["x,y_g"] * 3 + [" x , y_g ", "y_g,x", "x,y_g,note", "x,z"]))
    if header == "y_g,x":
        rows = [",".join(reversed(r.split(","))) for r in rows]
    elif header == "x,y_g,note":
        rows = [r + ",text" for r in rows]
    blank = draw(st.booleans())
    nl = draw(st.sampled_from(["\n", "\r\n"]))
    return nl.join([header] + (rows[:1] + [""] + rows[1:] if blank else rows)) + nl


@st.composite
def roads(draw, tmp_dir):
    kind = draw(st.sampled_from(KINDS))
    p = {"kind": draw(st.sampled_from([kind, kind.upper(), f" {kind}\t"]))}
    p["x_start"] = draw(st.floats(-3.0, 3.0))
    p["length"] = draw(st.one_of(st.floats(0.05, 3.0), st.floats(3.0, 40.0)))
    p["depth"] = draw(st.floats(-0.1, 0.1))
    p["height"] = draw(st.floats(-0.1, 0.1))
    p["amplitude"] = draw(st.floats(-0.05, 0.05))
    p["wavelength"] = draw(st.floats(0.05, 5.0))
    p["wavelength_end"] = draw(st.floats(0.02, 5.0))
    p["amplitude_ratio"] = draw(st.sampled_from([1.0, 0.0]) | st.floats(0.0, 3.0))
    p["sweep_type"] = draw(st.sampled_from([0, 1]))
    if kind == "sine_sweep" and draw(st.integers(0, 5)) == 0:  # equal wavelengths: log's d = 0
        p["wavelength_end"] = p["wavelength"]
    p["iso_class"] = draw(st.sampled_from("ABCDEFGH") | st.sampled_from(["c", " d ", "Z", ""]))
    p["seed"] = draw(st.sampled_from([0, 1, 42, 2**31 - 1, -1]) | st.integers(0, 2**31 - 1))
    p["envelope_radius"] = draw(st.sampled_from([0.0, 0.0, 0.318]) | st.floats(0.03, 0.5))
    if kind == "table":
        path = tmp_dir / f"road_{draw(st.integers(0, 10**9))}.csv"
        path.write_text(_csv_text(draw), newline="")
        p["table_file"] = str(path)
    lo, hi = p["x_start"] - 1.0, p["x_start"] + min(p["length"], 40.0) + 1.0
    if kind == "table":
        lo, hi = -6.0, 26.0
    n = draw(st.integers(1, 60))
    steps = [(draw(st.sampled_from([1e-3, 2e-3, 1e-4, 0.05])), {"x": draw(st.floats(lo, hi))})
             for _ in range(n)]
    if draw(st.integers(0, 11)) == 0:  # an invalid number now and then
        name = draw(st.sampled_from(["x_start", "length", "amplitude", "wavelength",
                                     "envelope_radius", "depth", "amplitude_ratio"]))
        p[name] = draw(st.sampled_from([-1.0, 0.0, math.nan, math.inf]))
    return p, steps


AGREE_RANDOM = Agreement(NAME)
OUTCOMES: Counter = Counter()  # (kind, envelope?, "ok" / first words of the error)


@pytest.fixture(scope="module")
def table_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("road_tables")


@pytest.mark.parametrize("tier", tiers(100))
def test_random_roads(dirs, table_dir, tier):
    @examples_settings(tier)
    @given(case=roads(table_dir))
    def check(case):
        params, steps = case
        names, rows_py, rows_nat, err = run_pair(dirs, params, steps)
        kind = params["kind"].strip().lower()
        env = "envelope" if params["envelope_radius"] > 0 else "point"
        OUTCOMES[kind, env, "ok" if err is None else " ".join(err.split()[:3])] += 1
        if rows_py:
            ratios = AGREE_RANDOM.compare(names, rows_py, rows_nat)
            assert max(ratios.values()) <= TOLERANCE, (ratios, params)

    check()
    AGREE_RANDOM.report("hypothesis: kinds, parameters, envelopes, tables, positions")
    print("\n".join(f"{n:4d} {k}" for k, n in sorted(OUTCOMES.items())))


AGREE_KINDS = Agreement(NAME)


@pytest.mark.parametrize("radius", [0.0, 0.318])
@pytest.mark.parametrize("kind", KINDS + ("sine_sweep log", "sine_sweep log ramp"))
def test_every_kind(dirs, tmp_path, kind, radius):
    """Each kind once, deterministically (hypothesis may miss one), over its whole feature;
    the sine sweep also logarithmic (ADAMS sweep_type 1) and with a changing amplitude."""
    kind, *variant = kind.split()
    params = {"kind": kind, "x_start": 1.0, "length": 12.0, "envelope_radius": radius,
              "wavelength": 2.0, "wavelength_end": 0.3, "iso_class": "E", "seed": 2024,
              "sweep_type": int("log" in variant), "amplitude_ratio": 0.25 if variant[1:] else 1.0}
    if kind == "table":
        path = tmp_path / "road.csv"
        xs = np.linspace(0.5, 9.0, 35)
        path.write_text("x,y_g\n" + "".join(f"{a!r},{0.03 * math.sin(3.0 * a)!r}\n"
                                             for a in xs.tolist()))
        params["table_file"] = str(path)
    steps = [(1e-3, {"x": float(x)}) for x in np.linspace(-1.0, 15.0, 4001)]
    names, rows_py, rows_nat, err = run_pair(dirs, params, steps)
    assert err is None and len(rows_py) == len(steps) + 1
    if kind != "flat":
        assert np.ptp(np.asarray(rows_py)[:, names.index("y_g")]) > 0.0
    ratios = AGREE_KINDS.compare(names, rows_py, rows_nat)
    assert max(ratios.values()) <= TOLERANCE, ratios


@pytest.mark.parametrize("length, iso_class, seed, radius", [
    (100.0, "A", 0, 0.0),            # 5000 grid points (2^3 5^4: mixed radix)
    (250.0, "H", 2**31 - 1, 0.318),  # 12500 points, under the envelope
    (100.06, "C", 42, 0.0),          # 5003 points, a prime: Bluestein
])
def test_iso8608_long_roads(dirs, length, iso_class, seed, radius):
    params = {"kind": "iso8608", "x_start": -3.0, "length": length, "iso_class": iso_class,
              "seed": seed, "envelope_radius": radius}
    xs = np.linspace(-4.0, length - 2.0, 5001)
    names, rows_py, rows_nat, err = run_pair(dirs, params, [(1e-3, {"x": float(x)}) for x in xs])
    assert err is None
    ratios = AGREE_KINDS.compare(names, rows_py, rows_nat)
    assert max(ratios.values()) <= TOLERANCE, ratios


def test_every_kind_table():
    if AGREE_KINDS.worst:
        AGREE_KINDS.report("every kind with and without the 0.318 m envelope; iso8608 roads of "
                           "100-250 m")


@pytest.mark.parametrize("params, message", [
    ({"kind": "Cobbles "}, "parameter 'kind' = 'cobbles' is invalid: must be one of flat, bump, "
                           "pothole, washboard, sine_sweep, iso8608, table"),
    ({"kind": "iso8608", "iso_class": " Z"},
     "parameter 'iso_class' = ' Z' is invalid: must be one of A-H (ISO 8608 road class)"),
    ({"kind": "iso8608", "seed": -3}, "expected non-negative integer"),
    ({"kind": "iso8608", "length": 0.04}, "parameter 'length' = 0.04 m is invalid: too short to "
                                          "contain a harmonic in [0.011, 2.83] cycles/m"),
    ({"kind": "sine_sweep", "wavelength": 0.2, "wavelength_end": 0.3},
     "parameter 'wavelength_end' = 0.3 m is invalid: must be <= wavelength = 0.2 m "
     "(decreasing wavelengths)"),
    ({"kind": "sine_sweep", "sweep_type": 2},
     "parameter 'sweep_type' = 2 is invalid: must be 0 (linear) or 1 (logarithmic)"),
    ({"kind": "sine_sweep", "sweep_type": -1},
     "parameter 'sweep_type' = -1 is invalid: must be 0 (linear) or 1 (logarithmic)"),
    ({"kind": "sine_sweep", "amplitude_ratio": -0.5},
     "parameter 'amplitude_ratio' = -0.5 is invalid: must be >= 0"),
    ({"kind": "bump", "length": -0.5}, "parameter 'length' = -0.5 m is invalid: must be > 0"),
    ({"envelope_radius": -0.1}, "parameter 'envelope_radius' = -0.1 m is invalid: must be >= 0"),
    ({"kind": "table", "table_file": ""},
     "parameter 'table_file' = '' is invalid: a file name is required"),
])
def test_invalid_parameters_same_message(dirs, params, message):
    *_, err = run_pair(dirs, params, [])
    assert err == message


@pytest.mark.parametrize("text", [
    "", " \n1,2\n", ",\n1,2\n",
    "x,y_g\n", "a,b\n1,2\n", "x;y_g\n1;2\n", "x,y_g\n1,2\n\n\n0.5,3\n",
    'x,"y_g"\n"1","2"\n"3","4e-1"\n', "x,y_g\n1,2,extra\n2\n", "x,y_g\r\n1,2\r\n3,4",
    "x,y_g\n1_000,2\n", "x,y_g\n1__0,2\n", "x,y_g\n0x10,2\n", "x,y_g\n1e999,2\n",
    "x,y_g\n  -Infinity ,2\n", 'x,y_g\n"1\n2",3\n', "x,y_g\n1,2\x00\n", "\ufeffx,y_g\n1,2\n",
    "y_g , x\n0.1,1\n0.2,2\n", "x,y_g,x\n1,2,3\n4,5\n",
])
def test_table_files_same_message(dirs, tmp_path, text):
    """CSV corner cases read as csv.DictReader + float() read them, or refused alike."""
    path = tmp_path / "road.csv"
    path.write_bytes(text.encode("utf-8"))
    names, rows_py, rows_nat, err = run_pair(dirs, {"kind": "table", "table_file": str(path)},
                                             [(1e-3, {"x": x}) for x in (0.5, 1.5, 3.0)])
    if err is None:
        assert rows_nat == rows_py


@pytest.mark.parametrize("params, x, message", [
    ({"kind": "bump"}, math.nan, "output 'y_g' = nan is not finite (inputs: x = nan)"),
    ({"kind": "washboard", "amplitude": 1e308, "wavelength": 0.1}, 0.02,
     "output 'slope' = inf is not finite (inputs: x = 0.02)"),
])
def test_step_errors_same_message(dirs, params, x, message):
    *_, err = run_pair(dirs, params, [(1e-3, {"x": -1.0}), (1e-3, {"x": x})])
    assert err == message


@pytest.mark.parametrize("params", [
    {"kind": "bump\u00a0"}, {"kind": "\u3000Pothole\u2029"},
    {"kind": "iso8608", "iso_class": "\u2003c\x1f", "length": 5.0},
    {"kind": "iso8608", "iso_class": "C\u00a0x"}, {"kind": "B\u00fcmp"},
])
def test_kind_and_class_stripped_as_python_does(dirs, params):
    """str.strip() removes Unicode whitespace too; both twins accept or refuse alike."""
    names, rows_py, rows_nat, err = run_pair(dirs, params, [(1e-3, {"x": x}) for x in (0.2, 3.0)])
    if rows_py:
        assert max(AGREE_KINDS.compare(names, rows_py, rows_nat).values()) <= TOLERANCE


def test_nan_position_on_a_tabulated_road_same_message(dirs):
    """The Python twin's IndexError text for x = NaN on a table (reported as a reference wart)."""
    *_, err = run_pair(dirs, {"kind": "bump", "envelope_radius": 0.2}, [(1e-3, {"x": math.nan})])
    assert err == "list index out of range"


def test_fmu_state_round_trip_bitwise(dirs):
    nat = Twin(dirs[0])
    try:
        assert nat.init(kind="iso8608", length=20.0, seed=7, envelope_radius=0.3) is None
        fmu = nat.slave.fmu
        nat.step(1e-3, x=3.3)
        state = fmu.getFMUstate()
        before = nat.values()
        blob = fmu.serializeFMUstate(state)
        assert nat.step(1e-3, x=7.1) != before
        fmu.setFMUstate(state)
        assert np.array(nat.values()).tobytes() == np.array(before).tobytes()
        nat.step(1e-3, x=9.0)
        restored = fmu.deSerializeFMUstate(blob)
        fmu.setFMUstate(restored)
        assert np.array(nat.values()).tobytes() == np.array(before).tobytes()
        fmu.freeFMUstate(restored)
        fmu.freeFMUstate(state)
    finally:
        nat.close()


# ------------------------------------------------------------------ numpy's generator in C

@pytest.fixture(scope="module")
def pcg64(tmp_path_factory):
    """fmus_native/lib/newt_pcg64.c alone as a shared library (ctypes)."""
    out = tmp_path_factory.mktemp("pcg64") / "newt_pcg64.so"
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror", "-O2",
                    "-shared", "-fPIC", "-o", str(out),
                    str(ROOT / "fmus_native" / "lib" / "newt_pcg64.c")], check=True)
    lib = ctypes.CDLL(str(out))
    lib.newt_pcg64_next64.restype = ctypes.c_uint64
    lib.newt_pcg64_uniform.restype = ctypes.c_double
    lib.newt_pcg64_uniform.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double]
    return lib


@pytest.mark.parametrize("seed", [0, 1, 42, 2**31 - 1, 2**32, 2**64 - 1, 2**100 + 12345,
                                  12345678901234567890123456789])
def test_pcg64_is_numpys_default_rng_bit_for_bit(pcg64, seed):
    words = []
    n = seed
    while True:
        words.append(n & 0xFFFFFFFF)
        n >>= 32
        if not n:
            break
    state = (ctypes.c_uint64 * 4)()
    pcg64.newt_pcg64_seed_words(state, (ctypes.c_uint32 * len(words))(*words),
                                ctypes.c_size_t(len(words)))
    ref = np.random.default_rng(seed)
    st_ = ref.bit_generator.state["state"]
    assert (state[0] << 64 | state[1], state[2] << 64 | state[3]) == (st_["state"], st_["inc"])
    want = ref.uniform(0.0, 2.0 * math.pi, size=3000)
    got = np.array([pcg64.newt_pcg64_uniform(state, 0.0, 2.0 * math.pi) for _ in range(3000)])
    assert want.tobytes() == got.tobytes()
    raw = np.random.default_rng(seed).bit_generator.random_raw(100)
    pcg64.newt_pcg64_seed_words(state, (ctypes.c_uint32 * len(words))(*words),
                                ctypes.c_size_t(len(words)))
    assert [pcg64.newt_pcg64_next64(state) for _ in range(100)] == [int(v) for v in raw]
