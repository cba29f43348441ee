"""Back-to-back helpers of the native-twin tests: the PythonFMU twin and the native twin of one
FMU driven with the same FMI calls, every output compared against its signal's range.

``Twin``          one FMU instance (FMPy, log captured) with the outputs read in one call
``model_error``   the model's own message in a twin's error log (layer prefixes stripped)
``run_pair``      both twins through the same parameters and steps, errors asserted equal
``Agreement``     worst |native - python| per variable, relative to the signal's range
``default_inputs`` the default scenario's signals (30 s at 1 ms, PythonFMU set), once a session
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from fmu_helpers import FMICallException, Slave, extract_fmu

TOLERANCE = 1e-10  # of each signal's range

_UNZIPPED: dict[str, Path] = {}
_DEFAULT: dict[str, dict] = {}


def unzipped(fmu: Path, tmp_path_factory) -> Path:
    """The FMU extracted once per session."""
    key = str(fmu)
    if key not in _UNZIPPED:
        _UNZIPPED[key] = extract_fmu(fmu, tmp_path_factory.mktemp(Path(fmu).stem))
    return _UNZIPPED[key]


def model_error(messages, start: int = 0) -> str | None:
    """The first error message's model text (from messages[start]): after "<instance>
    (<Model>): " and the layer's "initialisation failed: " / "doStep(...) failed: " /
    "evaluating ... failed: "."""
    for status, _, text in messages[start:]:
        if status in ("ERROR", "FATAL", "DISCARD"):
            text = text.split("): ", 1)[-1]
            return text.split("failed: ", 1)[-1]
    return None


class Twin:
    """One instance of one FMU; ``init`` and ``step`` return an error text instead of raising."""

    def __init__(self, unzipdir: Path, instance_name: str = "b2b"):
        self.slave = Slave(unzipdir, instance_name)
        self.outputs = [v.name for v in self.slave.md.modelVariables
                        if v.causality == "output" and v.type == "Real"]
        self._vrs = self.slave.real_vrs(self.outputs)
        self.error: str | None = None
        self._seen = 0  # messages already searched for an error

    def _new_error(self) -> str | None:
        err = model_error(self.slave.messages, self._seen)
        self._seen = len(self.slave.messages)
        return err

    def _fail(self) -> str:
        self.error = self._new_error() or self.error or "(error without a message)"
        return self.error

    def init(self, **params) -> str | None:
        try:
            self.slave.init(**params)
        except FMICallException:
            return self._fail()
        self.error = self._new_error()
        return self.error

    def values(self) -> list[float]:
        return list(self.slave.fmu.getReal(self._vrs))

    def step(self, h: float, **inputs):
        """Set the inputs, doStep(h), read every Real output: the values or an error text."""
        try:
            self.slave.set(**inputs)
            self.slave.step(h)
            self.error = self._new_error()
            return self.error if self.error else self.values()
        except FMICallException:
            return self._fail()

    def close(self):
        self.slave.close()


def run_pair(dirs, params: dict, steps):
    """The native (dirs[0]) and the Python (dirs[1]) twin from ``params`` through ``steps``
    [(h, {input: value})]: (output names, rows_py, rows_nat, error). The first error of
    either twin must be the other's too (asserted); it ends the run and is returned."""
    nat, py = Twin(dirs[0]), Twin(dirs[1])
    try:
        e_nat, e_py = nat.init(**params), py.init(**params)
        assert e_nat == e_py, f"initialisation: native {e_nat!r} != python {e_py!r} ({params})"
        rows_py, rows_nat = [], []
        if e_py is None:
            rows_py.append(py.values())
            rows_nat.append(nat.values())
            for h, inputs in steps:
                r_nat, r_py = nat.step(h, **inputs), py.step(h, **inputs)
                if isinstance(r_py, str) or isinstance(r_nat, str):
                    assert r_nat == r_py, f"{inputs}: native {r_nat!r} != python {r_py!r}"
                    return py.outputs, rows_py, rows_nat, r_py
                rows_py.append(r_py)
                rows_nat.append(r_nat)
        return py.outputs, rows_py, rows_nat, e_py
    finally:
        nat.close()
        py.close()


class Agreement:
    """Worst disagreement per variable over many runs: max |native - python| / range, where
    range = max - min of the Python twin's signal in that run (its max |value| if constant).
    The table: the worst ratio of a run, the worst diff and the largest range of all runs."""

    def __init__(self, fmu: str):
        self.fmu = fmu
        # name -> (worst diff / range of a run, worst diff, largest range) over the runs
        self.worst: dict[str, tuple[float, float, float]] = {}

    def add(self, name: str, ref, nat) -> float:
        ref = np.asarray(ref, dtype=float)
        nat = np.asarray(nat, dtype=float)
        diff = float(np.max(np.abs(nat - ref))) if ref.size else 0.0
        scale = float(np.ptp(ref)) if ref.size else 0.0
        if scale == 0.0:
            scale = float(np.max(np.abs(ref))) if ref.size else 0.0
        ratio = diff / scale if scale > 0.0 else (0.0 if diff == 0.0 else math.inf)
        r0, d0, s0 = self.worst.get(name, (0.0, 0.0, 0.0))
        self.worst[name] = (max(r0, ratio), max(d0, diff), max(s0, scale))
        return ratio

    def compare(self, names, ref_rows, nat_rows) -> dict[str, float]:
        """Per-variable ratios of two runs given as rows of output values."""
        ref = np.asarray(ref_rows, dtype=float).reshape(-1, len(names))
        nat = np.asarray(nat_rows, dtype=float).reshape(-1, len(names))
        return {n: self.add(n, ref[:, k], nat[:, k]) for k, n in enumerate(names)}

    def table(self, case: str) -> str:
        rows = [f"{self.fmu} ({case}): worst |native - python| per output",
                "| variable | worst diff | largest range | worst diff / range |",
                "|---|---|---|---|"]
        for name, (ratio, diff, scale) in self.worst.items():
            rows.append(f"| {name} | {diff:.3g} | {scale:.3g} | {ratio:.3g} |")
        return "\n".join(rows)

    def report(self, case: str) -> None:
        """Print the table (pytest -s / -rA) and append it to $NEWT_B2B_REPORT if set."""
        text = self.table(case)
        print("\n" + text)
        path = os.environ.get("NEWT_B2B_REPORT")
        if path:
            with open(path, "a") as fh:
                fh.write(text + "\n\n")


def pythonfmu_run(python_fmus, tmp_path_factory, system: str = "NewtFrontSuspension") -> dict:
    """Every signal of ``system``'s default scenario over the PythonFMU set (the
    NewtFrontSuspension SSP, or NewtHalfVehicle, packed from it), 30 s at 1 ms with the
    orchestrator's defaults (Jacobi, inputs held): ``{"time": array, "Component.variable":
    array}`` in the results' order; once per test run (:func:`shared_build.shared_build`), for
    the back-to-back tests' inputs and the whole-system comparisons alike."""
    if system not in _DEFAULT:
        from shared_build import shared_build

        def run(folder):
            from newt_cosim.ssp import half
            from newt_cosim.ssp import pack as ssp_pack
            from orchestrator import simulate

            pack = {"NewtFrontSuspension": ssp_pack.pack_ssp, "NewtHalfVehicle": half.pack}
            ssp = pack[system](python_fmus, folder / f"{system}.ssp")
            res = simulate(ssp, step=1e-3, progress=False)
            return {"time": np.asarray(res.time),
                    **{n: np.asarray(v) for n, v in res.values.items()}}

        _DEFAULT[system] = shared_build(tmp_path_factory, f"pythonfmu_run_{system}", run)
    return _DEFAULT[system]


def default_inputs(python_fmus, tmp_path_factory) -> dict:
    """Every signal of the default scenario (:func:`pythonfmu_run` of NewtFrontSuspension)."""
    return pythonfmu_run(python_fmus, tmp_path_factory)


# --------------------------------------------------------------------------- hypothesis tiers

#: examples of a random back-to-back test in the default tier: a fixed set (derandomized, the
#: same every run, so the coverage its table test asserts is the same too); the long tier
#: (``-m long``) draws the test's full count afresh
QUICK_EXAMPLES = 15


def tiers(full: int, quick: int = QUICK_EXAMPLES) -> list:
    """``tier`` parameters of a random back-to-back test: ``(quick, True)``, a fixed set in
    the default tier, and ``(full, False)``, fresh examples in the long tier."""
    import pytest

    return [pytest.param((quick, True), id="quick"),
            pytest.param((full, False), id="full", marks=pytest.mark.long)]


def examples_settings(tier, **more):
    """Hypothesis settings for one tier's examples (see :func:`tiers`)."""
    from hypothesis import HealthCheck, settings

    examples, fixed = tier
    return settings(max_examples=examples, deadline=None, database=None, derandomize=fixed,
                    suppress_health_check=[HealthCheck.too_slow,
                                           HealthCheck.function_scoped_fixture], **more)
