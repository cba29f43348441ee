"""Unilateral tyre contact of the exact zero-order-hold models (``quarter_car``, ``half_vehicle``).

A tyre cannot pull: it is airborne while its wheel is above the lift-off point, i.e. while the
**gap** ``x[pos] - u[road] - gap0`` (wheel height over the road, less the static deflection
``gap0 = N_t0 / k_t``) is positive; its dynamic force then stays ``N_t0`` (total load 0). Between
contact changes a model is linear in each **mode** (the tuple of airborne flags, one per tyre), so
a held-input step is its exact flow; this module finds where the mode changes and is the one place
that does it. A model gives only its equations: its tyres (:class:`Contact`), its mode's inputs,
its cached sub-step product and its exact flow over any time (see :class:`LiftOffStepping`).

The mode is a function of the state (no hidden discrete state: FMU state save/restore is the
model's state vector). The gaps are the event indicators of the contact: they change sign at
lift-off and touch-down (:func:`gaps`), and :func:`mode_of` is the mode after such an event.

Stepping (:meth:`LiftOffStepping._step_lift_off`): a step is split into equal sub-steps no longer
than ``detect_dt``; each is the mode's cached product, accepted unless its end is beyond a
boundary at all or one of the ``SAMPLES - 1`` interior samples at ``k h / SAMPLES`` is more than
``GAP_TOL`` beyond (one cached product of gap rows, :func:`gap_rows`). Such a sub-step is re-done
on the exact flow: sampled at ``linspace(0, rem, SAMPLES + 1)[1:]`` of what remains, the earliest
switch located by brentq where the gap is ``GAP_TOL`` past the boundary (so the new mode starts on
its own side and the next bracket after a bounce is a sign change), the tyre's mode flipped, and
on (at most ``MAX_SUBSTEP_SWITCHES`` switches in one sub-step: chattering contact).

The work of one step is bounded (:class:`WorkLimitError`; shorter steps work): at most
``MAX_SUBSTEPS`` sub-steps (checked first), ``MAX_RESOLVES`` of them re-done on the exact flow
(>= 9 matrix exponentials each) and ``MAX_SWITCHES`` contact switches in all. The native twins
share ``fmus_native/lib/newt_lift_off.c``, the same algorithm float for float.
"""

from __future__ import annotations

import itertools
import math
import types
from typing import NamedTuple, Sequence

import numpy as np

from .errors import (
    ParameterError,
    WorkLimitError,
    lift_off_substeps,
    too_many_resolves,
    too_many_switches,
)

__all__ = ["Contact", "gap", "gaps", "in_contact", "mode_of", "violation", "gap_rows",
           "LiftOffStepping"]


class Contact(NamedTuple):
    """One unilateral tyre of a model: its gap is ``x[pos] - u[road] - gap0`` (m, > 0
    airborne), its wheel's vertical speed ``x[vel]`` (m/s)."""

    pos: int      # state index of the wheel-centre height
    vel: int      # state index of its vertical speed
    road: int     # input index of the road height under it (the same in a mode's inputs)
    gap0: float   # N_t0 / k_t, m: the static tyre deflection


def gap(c: Contact, x, u) -> float:
    """The tyre's gap beyond its lift-off point, m (> 0: airborne)."""
    return x[c.pos] - u[c.road] - c.gap0


def gaps(contacts: Sequence[Contact], x, u) -> list[float]:
    """The event indicators of lift-off and touch-down: every tyre's :func:`gap`."""
    return [gap(c, x, u) for c in contacts]


def in_contact(c: Contact, x, u) -> bool:
    """True if the tyre is (or, at the boundary, stays) in compression."""
    g = gap(c, x, u)
    return g < 0.0 or (g == 0.0 and x[c.vel] <= 0.0)


def mode_of(contacts: Sequence[Contact], x, u) -> tuple[bool, ...]:
    """The mode of state ``x`` under inputs ``u``: airborne flags, one per tyre (the complement
    of :func:`in_contact`, written out: it runs once per step)."""
    mode = []
    for pos, vel, road, gap0 in contacts:
        g = x[pos] - u[road] - gap0
        mode.append(not (g < 0.0 or (g == 0.0 and x[vel] <= 0.0)))
    return tuple(mode)


def violation(c: Contact, x, u, airborne: bool) -> float:
    """How far the tyre is beyond its boundary in its mode, m: > 0 once the mode must switch."""
    g = gap(c, x, u)
    return -g if airborne else g


class GapRows(tuple):
    """The gap rows of :func:`gap_rows` with ``test(*x, *v)``: True if a row is beyond its limit
    (the rows compiled into one expression, constants inlined and summed left to right, so the
    test costs what a hand-unrolled one does).

    The rows of one sub-step differ little (the samples are a fraction of it apart), so the
    test first evaluates :func:`screen`'s bound, a third of the work, which proves every row
    below its limit in floating point while the tyre is clear of its boundary; only where it
    cannot are the rows summed. Either way ``test`` is the rows' own answer, bit for bit.

    A new sub-step size (an error-controlled master chooses one nearly every step) needs new
    rows: the expression is compiled once per shape with placeholder constants, and each set of
    rows gets a copy of that code with its own constants in their place."""

    def __new__(cls, rows, n: int):
        self = super().__new__(cls, rows)
        bound = _screen_values(rows, n)
        values = [v for r in rows for v in r]
        if bound is not None:
            values += [*bound[0], *bound[1], bound[2]]
        self.test = _compiled_test(len(rows), n, bound is not None, values)
        return self


#: relative slack of :func:`screen`'s bound, far above the rounding it must cover (about 1e-15)
SCREEN_SLACK = 1e-12


def _screen_values(rows, n: int):
    """``(c, e, limit)`` of :func:`screen`'s bound, or None (non-finite coefficients, no rows)."""
    if not rows:
        return None
    cols = list(zip(*rows, strict=True))
    c, e = [], []
    for j in range(n):
        lo, hi = min(cols[j]), max(cols[j])
        mid = 0.5 * (lo + hi)
        d = max(abs(r - mid) for r in cols[j])
        a = max(abs(lo), abs(hi))
        c.append(mid)
        e.append(d * (1.0 + SCREEN_SLACK) + SCREEN_SLACK * a)
    limit = min(cols[n])
    if not all(map(math.isfinite, c + e + [limit])):
        return None
    return c, e, limit


def _test_source(n_rows: int, n: int, screened: bool, const) -> str:
    """The lambda of ``GapRows.test`` for ``n_rows`` rows of ``n`` coefficients and a limit, with
    :func:`screen`'s bound in front if ``screened``; ``const()`` spells the next constant, in the
    order rows (coefficients, limit), then the bound's c, e and limit."""
    names = ", ".join(f"z{j}" for j in range(n))
    terms = " or ".join(
        "(" + " + ".join(f"({const()}) * z{j}" for j in range(n)) + f") > ({const()})"
        for _ in range(n_rows))
    if screened and terms:
        terms = f"not ({_bound_source(n, const)}) and ({terms})"
    return f"lambda {names}: {terms or 'False'}"


def _bound_source(n: int, const) -> str:
    """:func:`screen`'s expression; ``const()`` spells its constants: c, then e, then the limit."""
    centre = " + ".join(f"({const()}) * z{j}" for j in range(n))
    spread = " + ".join(f"({const()}) * (z{j} if z{j} >= 0.0 else -z{j})" for j in range(n))
    return f"(q := ({spread})) < 1e295 and ({centre}) + q < ({const()})"


_PLACEHOLDER = 1.0e6  # the k-th constant of a template is 1e6 + k (none of 0.0, 1e295)
_TEMPLATES: dict = {}  # (rows, n, screened) -> (code of the lambda, number of constants)


def _compiled_test(n_rows: int, n: int, screened: bool, values):
    """The test function of this shape with ``values`` as its constants (see :class:`GapRows`)."""
    key = (n_rows, n, screened)
    hit = _TEMPLATES.get(key)
    if hit is None:
        count = itertools.count()
        source = _test_source(n_rows, n, screened, lambda: repr(_PLACEHOLDER + next(count)))
        outer = compile(source, "<lift_off gap rows>", "eval")
        code = next(k for k in outer.co_consts if isinstance(k, type(outer)))
        hit = _TEMPLATES[key] = (code, next(count))
    code, k = hit
    if len(values) != k:
        raise ValueError(f"{len(values)} constants for a gap test of {k}")
    real = {_PLACEHOLDER + i: v for i, v in enumerate(values)}
    consts = tuple(real.get(c, c) if type(c) is float else c for c in code.co_consts)
    return types.FunctionType(code.replace(co_consts=consts), {"__builtins__": {}})


def screen(rows, n: int) -> str:
    """An expression in ``z0 .. z{n-1}`` that is True only if every row's left-to-right float sum
    ``s_k = r_k0 z0 + .. + r_k(n-1) z(n-1)`` is below its limit (so no row is beyond it), or ``""``
    (no bound: non-finite coefficients, no rows). ``GapRows.test`` evaluates it first.

    With ``c_j`` the middle of column j's range, ``D_j`` its half-width and ``A_j = max_k |r_kj|``:
    ``s_k <= c.z + sum_j D_j |z_j| + gamma_n sum_j A_j |z_j|`` (``gamma_n ~ n 2**-53``, the rounding
    of a sum of n products). The bound sums ``c.z + sum_j E_j |z_j|`` with
    ``E_j = D_j (1 + slack) + slack A_j``: the slack's ``1e-12 sum_j A_j |z_j|`` covers that
    rounding and the bound's own (under 1e-14 of the same sum) many times, so a computed bound
    below the least limit proves ``s_k < lim_k`` for every k. It is used only while
    ``sum_j E_j |z_j| < 1e295``: then no product ``r_kj z_j`` (at most ``1e12 E_j |z_j|``) nor any
    partial sum of a row can overflow. A NaN or infinite ``z`` makes the bound NaN or infinite,
    never below its limits: the rows decide then."""
    bound = _screen_values(rows, n)
    if bound is None:
        return ""
    c, e, limit = bound
    values = iter([*c, *e, limit])
    return _bound_source(n, lambda: repr(next(values)))


def gap_rows(contacts: Sequence[Contact], mode, A_s, B_s, samples: int,
             gap_tol: float) -> GapRows:
    """Gap rows of a sub-step whose flow over ``h / samples`` is ``x' = A_s x + B_s v`` (lists of
    rows; ``v`` the mode's inputs): for the interior samples k = 1 .. samples - 1 (tyre i
    fastest) the row ``(g_x..., g_v..., lim)`` with ``g_x . x + g_v . v > lim`` where the tyre is
    more than ``gap_tol`` beyond its boundary at ``k h / samples``: ``sign (x[pos] - v[road])`` on
    the flow ``A_s^k`` (sign -1 airborne), summed left to right in plain floats (as the native
    twin; numpy or Python's ``sum`` would sum otherwise)."""
    n, m = len(A_s), len(B_s[0])
    P = [[1.0 if j == c.pos else 0.0 for j in range(n)] for c in contacts]
    Q = [[0.0] * m for _ in contacts]
    rows = []
    for _ in range(1, samples):
        for i, c in enumerate(contacts):
            p, q = P[i], Q[i]  # P, Q = P @ A_s, Q + P @ B_s
            P[i] = [_dot_col(p, A_s, j) for j in range(n)]
            Q[i] = [q[j] + _dot_col(p, B_s, j) for j in range(m)]
            sign = -1.0 if mode[i] else 1.0
            row = P[i] + Q[i]
            row[n + c.road] -= 1.0  # the gap is x[pos] - u[road]: the road input's column
            rows.append(tuple(sign * v for v in row) + (sign * c.gap0 + gap_tol,))
    return GapRows(rows, n + m)


def _dot_col(p, M, j):
    acc = p[0] * M[0][j]
    for k in range(1, len(p)):
        acc += p[k] * M[k][j]
    return acc


class LiftOffStepping:
    """The lift-off stepping of a model's ``Discretisation`` (see the module docstring).

    The model sets ``contacts`` (its :class:`Contact` tuple), ``detect_dt`` and ``_stacks = {}``
    (the cache of :meth:`_stack_for` and of :meth:`_plan`) and implements:

    * ``_mode_inputs(u, mode)``: the mode's flow inputs from the held inputs ``u`` (an airborne
      tyre's constant force ``N_t0`` enters as an input);
    * ``_substep_matrices(h, mode)``: the cached matrices of a sub-step (opaque here);
    * ``_end(M, x, v)``: the sub-step's end state from them (the model's own product);
    * ``_sample_matrices(tau, mode)``: ``(A_s, B_s)`` of the flow over ``tau`` as lists of rows;
    * ``_exact_flow(x, tau, mode, u)``: the exact flow over any ``tau >= 0`` (uncached).
    """

    MAX_SUBSTEPS = 100_000       # ~0.1 s of plain float work
    MAX_RESOLVES = 1_000         # ~1 s at worst (no switch found: 9 exact flows each)
    MAX_SWITCHES = 64            # all tyres together; bouncing at the 20 Hz wheel hop: ~1.5 s
    MAX_SUBSTEP_SWITCHES = 16    # in one sub-step: chattering contact beyond
    GAP_TOL = 1e-13              # m: a switch is located this far past the boundary
    SAMPLES = 8                  # gap samples per sub-step and per re-done interval

    contacts: tuple[Contact, ...] = ()
    detect_dt: float

    def _stack_for(self, h: float, mode) -> tuple:
        """Cached ``(M, G)`` of a sub-step ``h`` in ``mode``: the model's matrices and the
        :func:`gap_rows` of its interior samples."""
        stacks = self._stacks
        key = (h, mode)
        hit = stacks.get(key)
        if hit is None:
            M = self._substep_matrices(h, mode)
            A_s, B_s = self._sample_matrices(h / self.SAMPLES, mode)
            hit = (M, gap_rows(self.contacts, mode, A_s, B_s, self.SAMPLES, self.GAP_TOL))
            if len(stacks) > 64:  # variable step sizes: keep the cache bounded
                stacks.clear()
            stacks[key] = hit
        return hit

    @staticmethod
    def _sampled(G: GapRows, x, v) -> bool:
        """True if an interior sample of the gap rows ``G`` is beyond its limit."""
        if type(x) is tuple and type(v) is tuple:  # the models' own states and inputs
            return G.test(*x, *v)
        if isinstance(x, np.ndarray):  # plain floats: numpy scalars cost 3x
            x = x.tolist()
        if isinstance(v, np.ndarray):
            v = v.tolist()
        return G.test(*x, *v)

    def _plan(self, dt: float, mode) -> tuple:
        """Cached ``(n, h, M, G, bounds)`` of a step ``dt`` in ``mode``: the sub-step count and
        size, the sub-step's matrices and gap rows (:meth:`_stack_for`) and each tyre's
        ``(pos, road, gap0, airborne)`` for the test of a sub-step's end."""
        stacks = self._stacks
        key = (dt, mode, "plan")
        plan = stacks.get(key)
        if plan is None:
            n = lift_off_substeps(dt, self.detect_dt, self.MAX_SUBSTEPS)
            h = dt / n
            M, G = self._stack_for(h, mode)
            bounds = tuple((pos, road, gap0, air)
                           for (pos, _, road, gap0), air in zip(self.contacts, mode, strict=True))
            plan = (n, h, M, G, bounds)
            if len(stacks) > 64:  # variable step sizes: keep the cache bounded
                stacks.clear()
            stacks[key] = plan
        return plan

    def _step_lift_off(self, x, u, dt: float):
        """State after ``dt`` with the held inputs ``u``, every contact change located."""
        mode = mode_of(self.contacts, x, u)
        n, h, M, G, bounds = self._plan(dt, mode)
        end, sampled = self._end, self._sampled
        v = self._mode_inputs(u, mode)
        resolves = switches = 0
        for _ in range(n):
            new = end(M, x, v)
            crossed = False  # a tyre beyond its boundary at all at the end (gap(), inline)
            for pos, road, gap0, air in bounds:
                g = new[pos] - u[road] - gap0
                if (g < 0.0) if air else (g > 0.0):
                    crossed = True
                    break
            if crossed or sampled(G, x, v):
                resolves += 1
                if resolves > self.MAX_RESOLVES:
                    raise WorkLimitError(too_many_resolves(self.MAX_RESOLVES, dt))
                new, mode, k = self._resolve(x, h, mode, u)
                switches += k
                if switches > self.MAX_SWITCHES:
                    raise WorkLimitError(too_many_switches(self.MAX_SWITCHES, dt))
                # the new mode's inputs, matrices and boundaries (the sub-step size stays)
                _, _, M, G, bounds = self._plan(dt, mode)
                v = self._mode_inputs(u, mode)
            x = new
        return x

    def _resolve(self, x, h: float, mode, u):
        """Propagate ``h`` from ``x`` locating every contact switch inside (brentq on the exact
        flow); returns ``(state, mode, number of switches)``."""
        from scipy.optimize import brentq

        tol, ns, cs = self.GAP_TOL, self.SAMPLES, self.contacts
        t = 0.0
        for k in range(self.MAX_SUBSTEP_SWITCHES):
            rem = h - t
            end = self._exact_flow(x, rem, mode, u)
            # sample the remaining interval so that a brief excursion is bracketed too
            taus = np.linspace(0.0, rem, ns + 1)[1:]
            v_lo = [violation(c, x, u, a) for c, a in zip(cs, mode, strict=True)]
            lo = hi = None
            prev = 0.0
            for j, tau in enumerate(taus):
                y = end if j == ns - 1 else self._exact_flow(x, tau, mode, u)
                v = [violation(c, y, u, a) for c, a in zip(cs, mode, strict=True)]
                if max(v) > tol:
                    lo, hi = prev, tau
                    break
                prev, v_lo = tau, v
            if hi is None:
                return end, mode, k

            def f(tau, i, x=x, mode=mode):
                return violation(cs[i], self._exact_flow(x, tau, mode, u), u, mode[i]) - tol

            roots = []
            for i in range(len(cs)):
                if v[i] > tol:
                    # f(lo) > 0 only at lo = 0 right after a switch: an immediate one
                    roots.append((lo if v_lo[i] - tol > 0.0 else
                                  brentq(f, lo, hi, args=(i,), xtol=1e-15,
                                         rtol=4 * np.finfo(float).eps), i))
            tau_star, i = min(roots)  # the first tyre on a tie
            x = self._exact_flow(x, tau_star, mode, u)
            t += tau_star
            mode = tuple(not a if kk == i else a for kk, a in enumerate(mode))
            if t >= h:
                return x, mode, k + 1
        raise ParameterError("tyre_lift_off", True, f"more than {self.MAX_SUBSTEP_SWITCHES} "
                             f"contact switches within {h:g} s: chattering contact (reduce "
                             "detect_dt)")
