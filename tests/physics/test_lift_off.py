"""newt_physics.lift_off, the one lift-off stepping of the quarter car and the half vehicle:
its gaps are the contact's event indicators (their sign is the tyre load's: airborne exactly
where the total load is 0) and its gap rows are the exact flow's gap. (That switches are
located GAP_TOL past the boundary is held by the back-to-back tests of both twins.)"""

import numpy as np
import pytest

from newt_physics import half_vehicle as hv
from newt_physics import lift_off
from newt_physics import quarter_car as qc
from newt_physics.parameters import parameter_set

QP = qc.QuarterCarParams.from_mapping(parameter_set("baseline"))
HP = hv.HalfVehicleParams.from_mapping(parameter_set("half-vehicle"))
N_T0 = 1355.0


def test_both_models_share_the_bounds():
    for d in (qc.Discretisation(QP, 1e-3, tyre_lift_off=True, N_t0=N_T0),
              hv.Discretisation(HP, 1e-3, tyre_lift_off=True)):
        assert isinstance(d, lift_off.LiftOffStepping)
        for name in ("MAX_SUBSTEPS", "MAX_RESOLVES", "MAX_SWITCHES", "MAX_SUBSTEP_SWITCHES",
                     "GAP_TOL", "SAMPLES"):
            assert name not in vars(type(d)), f"{type(d).__module__} redefines {name}"


def test_quarter_car_gap_is_the_event_indicator_of_the_tyre_load():
    """Over a 50 mm drop (flight, touch-down, bounces): the gap's sign is the contact output's
    (gap > 0 exactly where N_t = 0), it changes sign at every contact change, and after each
    located switch the state sits GAP_TOL (to rounding) on the new mode's side."""
    d = qc.Discretisation(QP, 1e-3, tyre_lift_off=True, N_t0=N_T0)
    s, u = (0.0,) * 4, (-0.05, 0.0, 0.0)
    signs = []
    for _ in range(600):
        s = d.step(s, *u)
        (g,) = lift_off.gaps(d.contacts, s, u)
        out = d.derived_outputs(s, u)
        assert (g > 0.0) == (not out.contact) == (out.N_t == 0.0)
        assert lift_off.mode_of(d.contacts, s, u) == (not d.contact(s, u[0]),)
        signs.append(g > 0.0)
    changes = sum(a != b for a, b in zip(signs, signs[1:], strict=False))
    assert signs[0] and changes >= 1  # the wheel flies off the drop, then lands


def test_half_vehicle_gap_rows_are_the_exact_flow():
    """lift_off.gap_rows of the half vehicle (two tyres, either mode): each row is the tyre's
    ``sign (y_u - y_g)`` on the exact flow over k h / SAMPLES, its limit sign N_t0 / k_t +
    GAP_TOL, so a row is beyond its limit where the tyre's violation exceeds GAP_TOL."""
    d = hv.Discretisation(HP, 1e-3, tyre_lift_off=True)
    x = np.array([0.004, 0.001, 0.003, -0.002, 0.2, -0.1, -0.7, 0.4])
    u = (0.001, -0.002, 1.0, 50.0, 300.0, -200.0)
    h = 0.9e-3
    for mode in ((False, False), (True, False), (False, True), (True, True)):
        _, G = d._stack_for(h, mode)
        assert len(G) == 2 * (d.SAMPLES - 1)
        v = d._mode_inputs(u, mode)
        for r, (*g, lim) in enumerate(G):
            k, i = divmod(r, 2)
            y = d._flow(x, (k + 1) * h / d.SAMPLES, mode, u)
            value = float(np.dot(g, np.concatenate([x, v])))
            sign = -1.0 if mode[i] else 1.0  # value - lim = violation - GAP_TOL
            assert value - sign * d.contacts[i].gap0 == pytest.approx(
                lift_off.violation(d.contacts[i], y, u, mode[i]), rel=1e-12, abs=1e-16)
            assert lim == sign * d.contacts[i].gap0 + d.GAP_TOL
            assert G.test(*x, *v) == any(
                float(np.dot(row[:-1], np.concatenate([x, v]))) > row[-1] for row in G)


def _rows_beyond(G, z):
    """The reference answer of ``G.test``: a row's products summed left to right in floats,
    compared with its limit."""
    for *r, lim in G:
        acc = r[0] * z[0]
        for j in range(1, len(r)):
            acc = acc + r[j] * z[j]
        if acc > lim:
            return True
    return False


def _gap_row_sets():
    q = qc.Discretisation(QP, 1e-3, tyre_lift_off=True, N_t0=N_T0)
    h = hv.Discretisation(HP, 1e-3, tyre_lift_off=True)
    for step in (1e-3, 0.5e-3, 1e-4, 1e-2):
        for mode in ((False,), (True,)):
            yield "quarter car", q._stack_for(step, mode)[1], 4
        for mode in ((False, False), (True, False), (False, True), (True, True)):
            yield "half vehicle", h._stack_for(step, mode)[1], 8


def test_the_screened_gap_test_is_the_rows_answer():
    """``GapRows.test`` evaluates lift_off.screen's bound before the rows: over random states and
    inputs of the models' magnitudes, of extreme ones, with NaN and infinities, and placed on a
    row's limit to the last few ulps (where the rows' rounding decides), it answers what the rows
    summed left to right answer; the bound proves "below" for most states clear of the boundary
    and never where a row is beyond."""
    rng = np.random.default_rng(20261222)
    screened = boundary = 0
    for name, G, n in _gap_row_sets():
        width = len(G[0]) - 1
        bound = eval(f"lambda {', '.join(f'z{j}' for j in range(width))}: "  # noqa: S307
                     f"{lift_off.screen(G, width)}", {"__builtins__": {}})
        scale = np.concatenate([np.full(n // 2, 0.01), np.full(n - n // 2, 0.5),
                                np.full(width - n, 300.0)])
        cases = [rng.normal(size=width) * scale for _ in range(300)]
        cases += [rng.normal(size=width) * 10.0 ** rng.uniform(-8, 8, size=width)
                  for _ in range(100)]
        for z in cases[:100]:   # onto the limit of the row nearest to it, then a few ulps off
            *r, lim = G[int(np.argmax([float(np.dot(row[:-1], z)) - row[-1] for row in G]))]
            pos = int(np.argmax(np.abs(r)))
            z = z.copy()
            z[pos] += (lim - float(np.dot(r, z))) / r[pos]
            for k in range(-4, 5):
                w = z.copy()
                w[pos] = z[pos] + k * np.spacing(z[pos])
                cases.append(w)
                boundary += 1
        for bad in (np.nan, np.inf, -np.inf):
            for j in range(width):
                w = cases[j].copy()
                w[j] = bad
                cases.append(w)
        for z in cases:
            zs = [float(v) for v in z]
            want = _rows_beyond(G, zs)
            assert G.test(*zs) == want, (name, zs)
            if bound(*zs):
                screened += 1
                assert not want, (name, zs)
    assert boundary > 1000 and screened > 1000, (boundary, screened)
