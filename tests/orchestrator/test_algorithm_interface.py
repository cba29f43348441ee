"""The algorithm / execution / observer split: every algorithm (fixed step Jacobi,
Gauss-Seidel and multi-rate, error-controlled, iterative coupling) feeds the same observer what
the results hold; the error-controlled one reports every rollback (C kernel and Python loop
alike); the settings object refuses a bad value naming its field; the controller's generated C
does what its Python does, bit for bit."""
import ctypes
import inspect
import math
import subprocess

import numpy as np
import pytest

from mass_lib import mass_ssp
from orchestrator import SimulationError, adaptive_kernel, controller, simulate, step_kernel
from orchestrator.observers import Layout, Observer, Recorder
from orchestrator.settings import (
    Algorithm,
    Coupling,
    ErrorControl,
    Experiment,
    Output,
    Settings,
)


class Log(Observer):
    """Keeps everything it is told."""

    def __init__(self):
        self.started, self.finished = [], 0
        self.t, self.Y, self.Z, self.rollbacks = [], [], [], []

    def start(self, layout, t0, n_rows=None, grid=None):
        self.started.append((layout, t0, n_rows, grid))

    def samples(self, t, Y, Z):
        self.t.extend(np.asarray(t, dtype=float).tolist())
        self.Y.extend(np.array(Y))
        self.Z.extend(np.array(Z))

    def rolled_back(self, t, step, reason):
        self.rollbacks.append((t, step, reason))

    def finish(self):
        self.finished += 1

    def values(self):
        layout = self.started[0][0]
        return layout.pick(np.array(self.Y), np.array(self.Z))


@pytest.fixture(scope="module")
def ssp(mass_system):
    return mass_system


def _rejected(res):
    """(time, step) of the attempts rolled back: rejected or discarded, not the failed one."""
    s = res.steps
    return [(t, h) for t, h, a, n in zip(s["time"], s["step"], s["accepted"], s["note"],
                                         strict=True)
            if not a and n != "over tolerance at min step"]


@pytest.mark.parametrize("kw", [
    dict(step=0.001),
    dict(step=0.001, algorithm="gauss-seidel", extrapolation=2),
    dict(step=0.001, component_steps={"B": 0.004}),
    dict(tolerance=1e-3),
    dict(tolerance=1e-3, algorithm="gauss-seidel"),
    dict(coupling="iterative", step=0.01),
], ids=["jacobi", "gauss-seidel", "multi-rate", "error-controlled", "error-controlled-gs",
        "iterative"])
def test_every_algorithm_feeds_the_same_observer(ssp, kw):
    log = Log()
    res = simulate(ssp, progress=False, observers=[log], **kw)
    assert res.status == "ok" and log.finished == 1 and len(log.started) == 1
    layout, t0, n_rows, grid = log.started[0]
    assert layout.names == res.names and t0 == 0.0
    fixed = "step" in kw and "coupling" not in kw
    assert (n_rows == len(res.time)) if fixed else n_rows is None
    # what the observer saw is what the results hold, point for point and bit for bit
    assert np.asarray(log.t).tobytes() == res.time.tobytes()
    assert log.values().tobytes() == res.data.tobytes()
    if fixed:
        assert log.rollbacks == []
    else:
        assert [(t, h) for t, h, _ in log.rollbacks] == _rejected(res)


@pytest.mark.parametrize("mode", ["python", "auto"])
def test_observer_sees_every_rollback(monkeypatch, mass_fmus, tmp_path, mode):
    monkeypatch.setenv("ORCHESTRATOR_STEP_KERNEL", mode)
    monkeypatch.setattr(adaptive_kernel, "_STATE", {})
    s = mass_ssp(tmp_path / "roll", mass_fmus)
    log = Log()
    # a large first step forces rejections
    res = simulate(s, tolerance=1e-3, step=0.02, progress=False, observers=[log])
    a = res.manifest["adaptive"]
    assert a["kernel"] == ("c" if mode == "auto" and adaptive_kernel.load()[0] is not None
                           else a["kernel"])
    assert a["steps_rejected"] >= 1
    assert len(log.rollbacks) == a["steps_rejected"]
    assert [(t, h) for t, h, _ in log.rollbacks] == _rejected(res)
    limiting = [n for n, acc in zip(res.steps["limiting"], res.steps["accepted"], strict=True)
                if not acc]
    assert [r for _, _, r in log.rollbacks] == limiting
    # the rolled-back steps are not among the recorded points
    assert np.asarray(log.t).tobytes() == res.time.tobytes()
    assert np.all(np.diff(res.time) > 0)


@pytest.mark.parametrize("mode", ["python", "auto"])
def test_discard_is_a_rollback(monkeypatch, mass_fmus, tmp_path, mode):
    monkeypatch.setenv("ORCHESTRATOR_STEP_KERNEL", mode)
    monkeypatch.setattr(adaptive_kernel, "_STATE", {})
    s = mass_ssp(tmp_path / "d", mass_fmus, params={"A.h_discard": 0.004, "A.t_discard": 0.5})
    log = Log()
    res = simulate(s, tolerance=1e-2, max_step=0.02, extrapolation=1, progress=False,
                   observers=[log])
    discards = [r for r in log.rollbacks if r[2] == "discard"]
    assert res.manifest["adaptive"]["discard_retries"] == len(discards) >= 1
    assert all(t >= 0.5 - 1e-9 for t, _, _ in discards)


def test_recorder_drops_points_after_a_rollback():
    """The rollback hook of the results' recorder: points after the restored time are void."""
    rec = Recorder()
    rec.start(Layout(["C.x", "C.n"], [("y", 1), ("z", 0)], 2, 1), 0.0)
    for k in range(5):
        rec.sample(0.1 * k, np.array([10.0 + k, 20.0 + k]), np.array([k]))
    rec.rolled_back(0.2, 0.1, "C.x")
    t, d = rec.data()
    assert t.tolist() == [0.0, 0.1, 0.2] and d[:, 0].tolist() == [20.0, 21.0, 22.0]
    assert d[:, 1].tolist() == [0.0, 1.0, 2.0] and rec.rollbacks == 1
    for k in range(3000):        # storage grows past its first allocation, nothing lost
        rec.sample(1.0 + k, np.array([0.0, k]), np.array([0]))
    t, d = rec.data()
    assert len(t) == 3003 and d[-1, 0] == 2999.0 and t[-1] == 3000.0


def test_failed_run_feeds_the_observer_up_to_the_failure(ssp):
    log = Log()
    with pytest.raises(SimulationError) as ei:
        simulate(ssp, tolerance=1e-9, min_step=1e-3, max_step=1e-2, progress=False,
                 observers=[log])
    res = ei.value.result
    assert log.finished == 1 and np.asarray(log.t).tobytes() == res.time.tobytes()
    assert len(res.time) >= 2


# --------------------------------------------------------------------------- settings

@pytest.mark.parametrize("make, field, value", [
    (lambda: Algorithm(name="newton"), "algorithm.name", "'newton'"),
    (lambda: Algorithm(step=-0.001), "algorithm.step", "-0.001"),
    (lambda: Algorithm(extrapolation=1.5), "algorithm.extrapolation", "1.5"),
    (lambda: Algorithm(init_max_iterations=0), "algorithm.init_max_iterations", "0"),
    (lambda: ErrorControl(tolerance=math.nan), "error_control.tolerance", "nan"),
    (lambda: ErrorControl(max_step="big"), "error_control.max_step", "'big'"),
    (lambda: Coupling(mode="strong"), "coupling.mode", "'strong'"),
    (lambda: Coupling(acceleration="aitken"), "coupling.acceleration", "'aitken'"),
    (lambda: Coupling(max_iterations=0), "coupling.max_iterations", "0"),
    (lambda: Experiment(stop_time=math.inf), "experiment.stop_time", "inf"),
    (lambda: Output(observers=("log",)), "output.observers", "'log'"),
])
def test_settings_name_the_bad_field_and_value(make, field, value):
    with pytest.raises(SimulationError) as ei:
        make()
    assert f"settings {field} = {value}:" in str(ei.value)


def test_bad_settings_refused_before_loading(ssp, monkeypatch):
    import orchestrator.execution as execution

    def boom(*a, **k):
        raise AssertionError("an FMU was loaded")
    monkeypatch.setattr(execution, "instantiate", boom)
    with pytest.raises(SimulationError, match=r"settings algorithm.name = 'gs'"):
        simulate(ssp, step=0.01, algorithm="gs")
    with pytest.raises(TypeError, match="'stepsize'"):
        simulate(ssp, stepsize=0.01)
    with pytest.raises(TypeError, match=r"second argument is an orchestrator.Settings, not 1.0"):
        simulate(ssp, 1.0, step=0.01)


def test_keywords_and_settings_are_one_path(ssp):
    """A Settings object, the same as keywords, and keywords over a Settings object: one run."""
    s = Settings(experiment=Experiment(stop_time=0.5),
                 algorithm=Algorithm(name="gauss-seidel", step=0.005, extrapolation=1),
                 output=Output(progress=False))
    a = simulate(ssp, s)
    b = simulate(ssp, stop_time=0.5, step=0.005, algorithm="gauss-seidel", extrapolation=1,
                 progress=False)
    c = simulate(ssp, Settings(algorithm=Algorithm(step=0.005)), stop_time=0.5,
                 algorithm="gauss-seidel", extrapolation=1, progress=False)
    assert a.data.tobytes() == b.data.tobytes() == c.data.tobytes()
    assert a.manifest["settings"]["algorithm"] == "gauss-seidel"
    assert Settings.from_keywords(step=0.005, stop_time=0.5, algorithm="gauss-seidel",
                                  extrapolation=1, progress=False) == s


# --------------------------------------------------------------------------- controller

def _c_library(tmp_path):
    """The controller's generated C with one exported wrapper per function."""
    ctypes_of = {"float": ctypes.c_double, "bool": ctypes.c_int, "int": ctypes.c_int64}
    cdecl = {"float": "double", "bool": "int", "int": "int64_t"}
    wrappers, sigs = [], {}
    for fn in controller.FUNCTIONS:
        sig = inspect.signature(fn)
        kinds = [p.annotation.__name__ for p in sig.parameters.values()]
        ret = sig.return_annotation.__name__
        args = ", ".join(f"{cdecl[k]} a{i}" for i, k in enumerate(kinds))
        call = ", ".join(f"a{i}" for i in range(len(kinds)))
        wrappers.append(f"{cdecl[ret]} w_{fn.__name__}({args}) "
                        f"{{ return ctl_{fn.__name__}({call}); }}")
        sigs[fn.__name__] = ([ctypes_of[k] for k in kinds], ctypes_of[ret], kinds)
    src = tmp_path / "ctl.c"
    src.write_text(controller.c_source() + "\n" + "\n".join(wrappers) + "\n")
    lib = tmp_path / "ctl.so"
    cc = step_kernel.os.environ.get("CC") or "cc"
    try:
        subprocess.run([cc, *step_kernel.CFLAGS, "-o", str(lib), str(src), "-lm"], check=True,
                       capture_output=True, timeout=120)
    except (OSError, subprocess.CalledProcessError) as exc:
        pytest.skip(f"no C compiler: {exc}")
    dll = ctypes.CDLL(str(lib))
    out = {}
    for name, (argtypes, restype, kinds) in sigs.items():
        f = getattr(dll, f"w_{name}")
        f.argtypes, f.restype = argtypes, restype
        out[name] = (f, kinds)
    return out


def test_generated_controller_is_the_python_one_bit_for_bit(tmp_path):
    lib = _c_library(tmp_path)
    rng = np.random.default_rng(20)

    def draw(kind):
        if kind == "bool":
            return int(rng.integers(0, 2))
        if kind == "int":
            return int(rng.integers(0, 12))
        # errors around 1, steps over decades, times, quanta (0: none) and exact edges
        return float(rng.choice([
            10 ** rng.uniform(-6, 1), rng.uniform(0, 3), 0.0, 1.0, 1e-3, 2e-3, 0.004,
            1e-3 * (1 + 1e-9), 10 ** rng.uniform(-12, 3)]))

    checked = 0
    for name, (f, kinds) in lib.items():
        py = getattr(controller, name)
        for _ in range(4000):
            args = [draw(k) for k in kinds]
            if name == "fit_step":           # t < t1, 0 < min_step <= max_step
                t, H, t1, lo, hi, q = args
                lo = lo or 1e-6
                hi = max(hi, lo)
                t1 = t + (t1 or 0.5) + lo
                args = [t, H, t1, lo, hi, q if rng.random() < 0.5 else 0.0]
            if name in ("error_order", "step_factor") and kinds[-1] == "float":
                args[-1] = float(rng.integers(1, 5))          # an order
            want = py(*args)
            got = f(*args)
            if isinstance(want, float):
                assert np.float64(got).tobytes() == np.float64(want).tobytes(), (name, args)
            else:
                assert int(got) == int(bool(want) if isinstance(want, (bool, np.bool_))
                                       else want), (name, args)
            checked += 1
    assert checked == 4000 * len(controller.FUNCTIONS)


def test_controller_translation_refuses_what_it_cannot_translate(monkeypatch):
    import ast
    src = "def bad(x: float) -> float:\n    for i in range(3):\n        x = x + 1\n    return x\n"
    fn = ast.parse(src).body[0]
    with pytest.raises(ValueError, match=r"controller.bad, line 2: For cannot be translated"):
        controller._C(fn, {}).function()


def test_adaptive_kernel_is_built_with_the_generated_controller(tmp_path, monkeypatch):
    monkeypatch.setenv("ORCHESTRATOR_CACHE_DIR", str(tmp_path))
    path = step_kernel._with_prelude(adaptive_kernel.SOURCE, controller.prelude())
    text = path.read_text()
    assert text.startswith(controller.c_source())
    assert "ctl_step_factor(1, E, order)" in text and "ctl_fit_step(" in text
    # the kernel's own source decides nothing of the controller itself
    own = adaptive_kernel.SOURCE.read_text()
    for literal in ("0.9", "0.2", "1.1", "1e-9", "H / 4"):
        assert literal not in own.split("*/", 1)[1], literal


def test_cli_options_build_the_settings_of_the_keywords():
    """`run` options and simulate()'s keywords give one Settings object (one path)."""
    from orchestrator.cli import build_parser, settings_from_args
    args = build_parser().parse_args([
        "run", "x.ssp", "--stop-time", "2", "--step", "0.01", "--algorithm", "gauss-seidel",
        "--extrapolation", "1", "--tolerance", "1e-3", "--max-step", "0.02",
        "--coupling", "iterative", "--coupling-tolerance", "1e-5", "--max-iterations", "7",
        "--set", "A.k=2", "--isolate", "B", "--call-timeout", "3", "--out", "runs/x",
        "--quiet"])
    got = settings_from_args(args)
    want = Settings.from_keywords(
        stop_time=2.0, step=0.01, algorithm="gauss-seidel", extrapolation=1, tolerance=1e-3,
        max_step=0.02, coupling="iterative", coupling_tolerance=1e-5, max_iterations=7,
        overrides=["A.k=2"], isolate=["B"], call_timeout=3.0, out_dir="runs/x",
        progress=False)
    assert got == want
