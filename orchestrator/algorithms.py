"""Fixed macro-step master algorithms (Jacobi, Gauss-Seidel) and multi-rate stepping.

The stepping order and the algebraic loops come from :mod:`orchestrator.graph`.

All Real values travel through one flat vector ``Hflat`` (every Real variable read from any
FMU, i.e. link sources and recorded variables, in ``R`` snapshot rows, plus sample rings of the
slow components and a trailing constant 1.0) and one flat input vector ``U`` (every connected
Real input, grouped by destination FMU). A connection is a row of gains over ``Hflat`` (units,
ssc:LinearTransformation and the extrapolation weights folded in). Each FMU has ctypes arrays
that alias its slices of ``Hflat``/``U`` so that the single batched fmi2GetReal/fmi2SetReal per
FMU per communication step reads/writes the numpy vectors directly: no per-step allocation,
dict lookup or logging.

Multi-rate: component ``c`` has a communication step ``m_c`` base (macro) steps long; it is
stepped at base steps ``n`` with ``n % m_c == 0`` over ``[t_n, t_n + m_c h]``. Its samples are
its outputs at its own communication points. A consumer ``d`` stepping over
``[t_n, t_n + m_d h]`` uses the source's samples at communication points

* ``<= t_n`` (Jacobi), or
* ``<= t_n + m_d h`` among those already computed (Gauss-Seidel; with one rate this is the
  classic "sources earlier in the order give their end-of-step value").

Input extrapolation (``order`` k = 0, 1, 2): the input is held constant over the consumer's
step at the mean over that step of the polynomial through the newest k+1 usable samples of the
source (k = 0: the newest sample; with one rate and k = 1: the mid-step value). Until enough
samples exist the order is lowered. Between its own steps a slow component's outputs are held
(recorded at their last communication point); Integer/Boolean outputs of a slow component are
read when the base time reaches its communication point. The schedule (which FMU steps, which
weights) is periodic in the base step and precomputed per phase.
"""

import ctypes
import functools
import math

import numpy as np
from fmpy.fmi2 import fmi2Integer, fmi2Real
from numpy.polynomial import polynomial as P

from .errors import SimulationError
from .fmu_instance import vr_array
from .graph import algebraic_loops, gauss_seidel_order

ALGORITHMS = ("jacobi", "gauss-seidel")
INF = float("inf")
MAX_SCHEDULE_VALUES = 20_000_000     # doubles in all precomputed gain matrices (160 MB)


# --------------------------------------------------------------------------- schedule

def step_mean_weights(nodes, length=1.0):
    """Weights w_i with ``sum w_i y_i`` = mean over ``[0, length]`` of the polynomial through
    the samples ``(nodes[i], y_i)`` (Lagrange form; nodes in any unit, distinct)."""
    xs = [float(x) for x in nodes]
    w = []
    for j, xj in enumerate(xs):
        basis = np.array([1.0])
        for m, xm in enumerate(xs):
            if m != j:
                basis = P.polymul(basis, np.array([-xm, 1.0]) / (xj - xm))
        integ = P.polyint(basis)
        w.append((P.polyval(length, integ) - P.polyval(0.0, integ)) / length)
    return np.array(w)


@functools.lru_cache(maxsize=4096)
def _step_means(nodes, length):
    """:func:`step_mean_weights`, cached (a long schedule repeats the same few node sets)."""
    w = step_mean_weights(nodes, length)
    w.setflags(write=False)
    return w


def newest_sample(n, m_src, m_dst, jacobi, fresh):
    """Index j of the newest source sample (time ``j * m_src`` base steps) a consumer stepping
    over base steps ``[n, n + m_dst]`` may use (module docstring); ``fresh``: the source comes
    earlier in the Gauss-Seidel order."""
    if jacobi:
        return n // m_src
    computed = n // m_src + 1 if fresh else -(-n // m_src)
    return min(computed, (n + m_dst) // m_src)


def input_weights(n, m_src, m_dst, k, jacobi, fresh):
    """``(j, w)``: a consumer stepping from base step ``n`` holds its input at
    ``sum_i w[i] * y[j - i]`` (``y[j]``: the source's sample at base step ``j * m_src``), the
    mean over its step of the polynomial through the newest ``min(k, j) + 1`` usable samples
    (:func:`newest_sample`; the order is lowered until enough samples exist)."""
    j = newest_sample(n, m_src, m_dst, jacobi, fresh)
    nodes = tuple((j - i) * m_src - n for i in range(min(k, j) + 1))
    return j, _step_means(nodes, m_dst)


def schedule_period(multiples, R, R_c, k):
    """``(N0, P)``: the schedule's ``N0 = k * max(m)`` start-up phases (lowered orders), then
    its period ``P`` in base steps (every step multiple, ring and snapshot row repeats)."""
    N0 = k * (max(multiples) if multiples else 1)
    period = R
    for m, r in zip(multiples, R_c, strict=True):
        period = math.lcm(period, m, m * max(r, 1))
    return N0, period


def input_gains(links, layout, k, jacobi, pos, nphase):
    """One gain matrix per phase n: ``U = G[n] @ Hflat`` is every connected Real input
    (row i: ``links[i]``) held over a step from phase n, i.e. the connection gain times the
    extrapolation weights over the source's samples, plus its offset (last column, times the
    constant 1.0). ``pos``: place of each component in the stepping order."""
    mult = layout.multiples
    G = [np.zeros((len(links), layout.width)) for _ in range(nphase)]
    for row, lk in enumerate(links):
        c, d = lk.src, lk.dst
        local = layout.ypos[(c, lk.src_var.name)] - layout.ystart[c]
        fresh = (not jacobi) and pos[c] < pos[d]
        for n in range(0, nphase, mult[d]):     # d steps only there: other rows stay unused
            g = G[n]
            g[row, -1] = lk.offset
            j, w = input_weights(n, mult[c], mult[d], k, jacobi, fresh)
            for i, wi in enumerate(w):
                g[row, layout.column(c, j - i, local)] += lk.gain * wi
    return G


# --------------------------------------------------------------------------- buffer layout

def read_variables(system, recorded):
    """Per component the Real, the Integer/Enumeration and the Boolean variables read after
    each of its steps: connection sources, then recorded variables (once each, no Strings)."""
    ncomp = len(system.components)
    yvars, ivars, bvars = ([[] for _ in range(ncomp)] for _ in range(3))

    def want(ci, var):
        lst = yvars if var.type == "Real" else bvars if var.type == "Boolean" else ivars
        if all(v.name != var.name for v in lst[ci]):
            lst[ci].append(var)

    for lk in system.links:
        want(lk.src, lk.src_var)
    for ci, var in recorded:
        if var.type != "String":
            want(ci, var)
    return yvars, ivars, bvars


class BufferLayout:
    """Where every value read from the FMUs lives (:class:`Master`, Notes).

    ``Hflat`` (float64): ``R`` snapshot rows of ``ny`` Real values (component after component;
    ``rows`` are views of them), then a ring of ``R_c[c]`` samples per slow component (ring
    ``c`` at ``ring_lo[c]``), then the constant 1.0 that carries the connection offsets.
    ``Z`` (int32): the ``nz`` Integer/Boolean values. ``ypos`` / ``zpos``: (component index,
    variable name) -> index in a row / in ``Z``.
    """

    def __init__(self, system, recorded, multiples, k):
        ncomp = len(system.components)
        self.multiples = multiples
        self.yvars, self.ivars, self.bvars = read_variables(system, recorded)
        self.R = R = 1 if k == 0 else k + 2
        self.R_c = [(k + 2 if k else 2) if m > 1 else 0 for m in multiples]
        self.ystart, off = [], 0
        for ci in range(ncomp):
            self.ystart.append(off)
            off += len(self.yvars[ci])
        self.ny = ny = off
        self.ypos = {(ci, v.name): self.ystart[ci] + j for ci in range(ncomp)
                     for j, v in enumerate(self.yvars[ci])}
        self.ring_lo, off = {}, R * ny
        for ci in range(ncomp):
            if multiples[ci] > 1:
                self.ring_lo[ci] = off
                off += self.R_c[ci] * len(self.yvars[ci])
        self.width = off + 1
        self.Hflat = np.zeros(self.width)
        self.Hflat[-1] = 1.0
        self.rows = [self.Hflat[r * ny:(r + 1) * ny] for r in range(R)]
        self.zpos, zoff = {}, 0
        for ci in range(ncomp):
            for var in self.ivars[ci] + self.bvars[ci]:
                self.zpos[(ci, var.name)] = zoff
                zoff += 1
        self.nz = zoff
        self.Z = np.zeros(max(zoff, 1), dtype=np.int32)

    def column(self, ci, j, local):
        """Hflat index of sample j of Real read number ``local`` of component ci."""
        if self.multiples[ci] > 1:
            return self.ring_lo[ci] + (j % self.R_c[ci]) * len(self.yvars[ci]) + local
        return (j % self.R) * self.ny + self.ystart[ci] + local

    def real_array(self, offset, n):
        """A ctypes ``fmi2Real[n]`` aliasing ``Hflat[offset:offset + n]`` (None if n = 0)."""
        return (fmi2Real * n).from_buffer(self.Hflat, 8 * offset) if n else None

    def int_array(self, offset, n):
        """A ctypes ``fmi2Integer[n]`` aliasing ``Z[offset:offset + n]`` (None if n = 0)."""
        return (fmi2Integer * n).from_buffer(self.Z, 4 * offset) if n else None


# --------------------------------------------------------------------------- slot binding

class _Slot:
    """Per-FMU precomputed arrays for the hot loop."""
    __slots__ = ("inst", "comp", "y_vr", "y_n", "y_bufs", "y_lo", "y_hi", "u_vr", "u_n",
                 "u_buf", "u_view", "ig_vr", "ig_n", "ig_buf", "bg_vr", "bg_n", "bg_buf",
                 "iu_vr", "iu_n", "iu_buf", "bu_vr", "bu_n", "bu_buf", "int_links",
                 "src_vr", "src_n", "src_buf", "src_fns", "other", "step_multiple", "slow",
                 "ring", "ring_bufs", "R_c", "snap_views", "index", "uoff")


def bind_slots(system, instances, layout, links, sources, U):
    """One :class:`_Slot` per FMU: ctypes arrays aliasing its outputs in ``layout.Hflat`` and
    its inputs in ``U`` (``links``: the Real connections grouped by destination, as the rows
    of ``U``), and the rare Integer/Boolean and input-manipulator path."""
    slots, uoff = [], 0
    for ci, comp in enumerate(system.components):
        s = _Slot()
        s.index, s.inst, s.comp = ci, instances[ci], comp
        _bind_outputs(s, layout)
        _bind_inputs(s, [lk for lk in links if lk.dst == ci], U, uoff)
        uoff += s.u_n
        _bind_other(s, system, layout, sources)
        slots.append(s)
    return slots


def _bind_outputs(s, layout):
    """Real reads: one array per snapshot row (base rate) or ring sample (slow)."""
    ci = s.index
    s.step_multiple = layout.multiples[ci]
    s.slow = s.step_multiple > 1
    yvars = layout.yvars[ci]
    s.y_lo, s.y_n = layout.ystart[ci], len(yvars)
    s.y_hi = s.y_lo + s.y_n
    s.y_vr = vr_array([v.valueReference for v in yvars])
    s.y_bufs = [layout.real_array(r * layout.ny + s.y_lo, s.y_n) for r in range(layout.R)]
    s.snap_views = [row[s.y_lo:s.y_hi] for row in layout.rows]
    s.R_c = layout.R_c[ci]
    if s.slow:
        lo, n = layout.ring_lo[ci], s.y_n
        s.ring = [layout.Hflat[lo + r * n:lo + (r + 1) * n] for r in range(s.R_c)]
        s.ring_bufs = [layout.real_array(lo + r * n, n) for r in range(s.R_c)]
    else:
        s.ring, s.ring_bufs = None, None


def _bind_inputs(s, links, U, uoff):
    """Connected Real inputs: the slice ``U[uoff:uoff + len(links)]``."""
    s.u_n = len(links)
    s.uoff = uoff
    s.u_vr = vr_array([lk.dst_var.valueReference for lk in links])
    s.u_view = U[uoff:uoff + s.u_n]
    s.u_buf = (fmi2Real * s.u_n).from_buffer(U, 8 * uoff) if s.u_n else None


def _bind_other(s, system, layout, sources):
    """Integer/Boolean reads and connections, input manipulators: plain Python, rare."""
    ci = s.index
    iv, bv = layout.ivars[ci], layout.bvars[ci]
    s.ig_n, s.bg_n = len(iv), len(bv)
    s.ig_vr = vr_array([v.valueReference for v in iv])
    s.bg_vr = vr_array([v.valueReference for v in bv])
    s.ig_buf = layout.int_array(layout.zpos[(ci, iv[0].name)], s.ig_n) if iv else None
    s.bg_buf = layout.int_array(layout.zpos[(ci, bv[0].name)], s.bg_n) if bv else None
    il = [lk for lk in system.links if lk.dst == ci and lk.type != "Real"]
    li = [lk for lk in il if lk.type != "Boolean"]
    lb = [lk for lk in il if lk.type == "Boolean"]
    s.iu_n, s.bu_n = len(li), len(lb)
    s.iu_vr = vr_array([lk.dst_var.valueReference for lk in li])
    s.bu_vr = vr_array([lk.dst_var.valueReference for lk in lb])
    s.iu_buf = (fmi2Integer * s.iu_n)()
    s.bu_buf = (fmi2Integer * s.bu_n)()
    s.int_links = ([layout.zpos[(lk.src, lk.src_var.name)] for lk in li],
                   [layout.zpos[(lk.src, lk.src_var.name)] for lk in lb])
    mine = [src for src in sources if src.component == ci]
    s.src_n = len(mine)
    s.src_vr = vr_array([src.variable.valueReference for src in mine])
    s.src_buf = (fmi2Real * s.src_n)()
    s.src_fns = [src.value for src in mine]
    s.other = bool(s.iu_n or s.bu_n or s.src_n)


# --------------------------------------------------------------------------- master

def _step_multiples(comps, step_multiples):
    """The checked multiples as a list (default: all 1)."""
    mult = list(step_multiples) if step_multiples is not None else [1] * len(comps)
    if len(mult) != len(comps):
        raise SimulationError(f"{len(mult)} communication step multiples for {len(comps)} "
                              "components")
    for c, m in zip(comps, mult, strict=True):
        if not (isinstance(m, int) and m >= 1):
            raise SimulationError(f"communication step multiple of '{c.name}' must be an "
                                  f"integer >= 1, not {m!r}", component=c.name)
    return mult


class Master:
    """Fixed-step (multi-rate) co-simulation master over instantiated FMUs.

    Parameters
    ----------
    system : orchestrator.system.System
    instances : list of FMUInstance
        In system component order, instantiated (initialised before :meth:`step`).
    algorithm : {'jacobi', 'gauss-seidel'}
    extrapolation : {0, 1, 2}
    recorded : list of (component index, ModelVariable)
        Variables that must be read every step (besides the connection sources).
    sources : list of orchestrator.sources.Source, optional
        Input manipulators, evaluated at the start of every communication step of their FMU.
    step_multiples : list of int, optional
        Communication step of each component in base (macro) steps, in component order
        (:func:`orchestrator.multirate.resolve_steps`); default: every component at the base
        step (1).

    Notes
    -----
    Snapshot rows: ``R`` rows of ``ny`` values (R = 1 without extrapolation, k + 2 with); row
    ``n % R`` holds every variable at t_n (a slow component's at its last communication point),
    which is what the recorder copies. Base-rate FMUs write their outputs straight into the
    next snapshot row, so these rows are also their sample history. A slow FMU (multiple > 1)
    writes into its own ring of ``k + 2`` samples; at each base step its current sample is
    copied into the snapshot row (one small copy, only when R > 1 or at its communication
    points). The inputs of all FMUs are one matrix-vector product ``U = G[phase] @ Hflat``;
    ``G[phase]`` holds connection gains times extrapolation weights and the offsets in its last
    column, for each phase of the periodic schedule.
    """

    def __init__(self, system, instances, algorithm="jacobi", extrapolation=0, recorded=(),
                 sources=(), step_multiples=None):
        if algorithm not in ALGORITHMS:
            raise SimulationError(f"unknown algorithm {algorithm!r} (use {ALGORITHMS})")
        if extrapolation not in (0, 1, 2):
            raise SimulationError(f"extrapolation order must be 0, 1 or 2, not {extrapolation!r}")
        comps = system.components
        self.system = system
        self.algorithm = algorithm
        self.jacobi = jacobi = algorithm == "jacobi"
        self.k = k = int(extrapolation)
        self.multiples = mult = _step_multiples(comps, step_multiples)
        self.loops = algebraic_loops(system)
        if jacobi:
            self.order, self.broken = list(range(len(comps))), []
        else:
            self.order, self.broken = gauss_seidel_order(system)

        # buffer layout; the recorder and the hot loop read these attributes directly
        lay = self.layout = BufferLayout(system, recorded, mult, k)
        self.R, self.ny, self.nz = lay.R, lay.ny, lay.nz
        self.ypos, self.zpos, self._yvars = lay.ypos, lay.zpos, lay.yvars
        self.Hflat, self.rows, self.Z = lay.Hflat, lay.rows, lay.Z

        # schedule: phases 0..N0-1 (start-up, lowered orders), then the period P
        self.N0, self.P = schedule_period(mult, lay.R, lay.R_c, k)
        nphase = self.N0 + self.P
        links = [lk for ci in range(len(comps)) for lk in system.links
                 if lk.type == "Real" and lk.dst == ci]       # grouped by destination FMU
        self.nu = len(links)
        if nphase * max(self.nu, 1) * lay.width > MAX_SCHEDULE_VALUES:
            raise SimulationError(
                "the communication step multiples "
                f"{dict(zip([c.name for c in comps], mult, strict=True))} "
                f"give a schedule period of {self.P} base steps, too long to precompute; use "
                "multiples with a small common multiple (e.g. 1, 2, 5, 10)")
        pos = {c: p for p, c in enumerate(self.order)}
        self.G = input_gains(links, lay, k, jacobi, pos, nphase)

        # slot binding: each FMU's ctypes views of Hflat and U
        self.U = np.zeros(max(self.nu, 1))
        self.slots = bind_slots(system, instances, lay, links, sources, self.U)
        self._h = None
        self._phases = None
        self.compiled = None    # the step kernel's program of these plans (step_kernel)
        self.program_reuses = 0
        self.n_steps_done = 0

    def reset(self):
        """Back to the state of a new master over the same (reset) instances, plans kept
        (:mod:`orchestrator.reuse`): every value buffer zeroed (Hflat's constant 1.0 put
        back), no step done."""
        self.Hflat[:] = 0.0
        self.Hflat[-1] = 1.0
        self.Z[:] = 0
        self.U[:] = 0.0
        for s in self.slots:
            for buf in (s.iu_buf, s.bu_buf, s.src_buf):
                ctypes.memset(buf, 0, ctypes.sizeof(buf))
        self.n_steps_done = 0

    # ------------------------------------------------------------------ per-phase plans

    def _build_plans(self, h):
        """Per phase: (G, stepping plan, snapshot copies, deferred Integer/Boolean reads,
        rows to check, deferred Real reads). Built on the first step (the step sizes depend
        on h).

        Jacobi: the components that can post their doStep without waiting for it (an isolated
        FMU, :meth:`~orchestrator.isolation.IsolatedInstance.post_steps`) step first and
        have their outputs read after the others stepped (the deferred Real reads), so that
        their child process computes while the master steps the rest. Every input of a
        Jacobi step comes from the previous communication point: the order changes no
        value."""
        R, jacobi = self.R, self.jacobi
        posting = set()
        if jacobi:
            for s in self.slots:
                post = getattr(s.inst, "post_steps", None)
                if post is not None:
                    post()
                    posting.add(s.index)
        phases = []
        for n in range(self.N0 + self.P):
            q = (n + 1) % R
            plan, copies, zget, checks, yget = [], [], [], [(self.rows[q], h)], []
            for ci in self.order:
                s = self.slots[ci]
                m = s.step_multiple
                stepping = n % m == 0
                if stepping:
                    if s.slow:
                        r = (n // m + 1) % s.R_c
                        ybuf = s.ring_bufs[r]
                        if s.y_n:
                            checks.append((s.ring[r], m * h))
                    else:
                        ybuf = s.y_bufs[q]
                    has_z = bool(s.ig_n or s.bg_n)
                    z_now = has_z and not jacobi and not s.slow
                    if has_z and not z_now and not s.slow:
                        zget.append(s)          # Jacobi: read after every FMU has stepped
                    G = None if jacobi else self.G[n][s.uoff:s.uoff + s.u_n]
                    inst = s.inst
                    late = s.index in posting
                    entry = (inst, inst.component, inst.c_set_real, inst.c_do_step,
                             inst.c_get_real, s.u_vr, s.u_n, s.u_buf, s.u_view, G, s.y_vr,
                             0 if late else s.y_n, ybuf, m * h, s.other, z_now, s)
                    if late:
                        plan.insert(sum(e[-1].index in posting for e in plan), entry)
                        if s.y_n:
                            yget.append((inst, inst.component, inst.c_get_real, s.y_vr,
                                         s.y_n, ybuf, m * h, s))
                    else:
                        plan.append(entry)
                if s.slow:
                    published = (n + 1) % m == 0   # base time reaches its communication point
                    if s.y_n and (published or R > 1):
                        copies.append((s.snap_views[q], s.ring[((n + 1) // m) % s.R_c]))
                    if published and (s.ig_n or s.bg_n):
                        zget.append(s)
            phases.append((self.G[n], tuple(plan), tuple(copies), tuple(zget), tuple(checks),
                           tuple(yget)))
        self._phases = phases
        self._h = h

    def describe(self):
        """Settings for the manifest."""
        return {"algorithm": self.algorithm, "extrapolation": self.k,
                "order": [self.system.components[i].name for i in self.order],
                "algebraic_loops": self.loops, "broken_connections": self.broken,
                "step_multiples": {c.name: m for c, m in
                                   zip(self.system.components, self.multiples, strict=True)},
                "schedule_period": self.P}

    # ------------------------------------------------------------------ helpers

    def current_row(self, n_done):
        """The value row holding the outputs after ``n_done`` steps."""
        return self.rows[n_done % self.R]

    def read_outputs(self):
        """Read every FMU's outputs (after initialisation) into all history rows."""
        for s in self.slots:
            inst = s.inst
            if s.y_n:
                buf = s.ring_bufs[0] if s.slow else s.y_bufs[0]
                st = inst.c_get_real(inst.component, s.y_vr, s.y_n, buf)
                if st > 1:
                    inst.raise_status("fmi2GetReal", st, None)
                if s.slow:
                    for r in range(1, s.R_c):
                        s.ring[r][:] = s.ring[0]
                    s.snap_views[0][:] = s.ring[0]
            self._get_z(s, None)
        for r in range(1, self.R):
            self.rows[r][:] = self.rows[0]

    def _get_z(self, s, t):
        inst = s.inst
        if s.ig_n:
            st = inst.c_get_integer(inst.component, s.ig_vr, s.ig_n, s.ig_buf)
            if st > 1:
                inst.raise_status("fmi2GetInteger", st, t)
        if s.bg_n:
            st = inst.c_get_boolean(inst.component, s.bg_vr, s.bg_n, s.bg_buf)
            if st > 1:
                inst.raise_status("fmi2GetBoolean", st, t)

    def _set_other(self, s, t):
        """Integer/Boolean links and input manipulators (not on the all-Real fast path)."""
        Z = self.Z
        inst = s.inst
        if s.iu_n:
            for j, z in enumerate(s.int_links[0]):
                s.iu_buf[j] = int(Z[z])
            st = inst.c_set_integer(inst.component, s.iu_vr, s.iu_n, s.iu_buf)
            if st > 1:
                inst.raise_status("fmi2SetInteger", st, t)
        if s.bu_n:
            for j, z in enumerate(s.int_links[1]):
                s.bu_buf[j] = 1 if Z[z] else 0
            st = inst.c_set_boolean(inst.component, s.bu_vr, s.bu_n, s.bu_buf)
            if st > 1:
                inst.raise_status("fmi2SetBoolean", st, t)
        if s.src_n:
            for j, fn in enumerate(s.src_fns):
                v = float(fn(t))
                if not math.isfinite(v):
                    raise SimulationError(f"input manipulator for '{s.comp.name}' returned {v} "
                                          f"at t={t:.6g}", component=s.comp.name, time=t)
                s.src_buf[j] = v
            st = inst.c_set_real(inst.component, s.src_vr, s.src_n, s.src_buf)
            if st > 1:
                inst.raise_status("fmi2SetReal", st, t)

    def step(self, n, t, h, first=0):
        """Advance the base time from t to t + h (base step number n, 0-based): every FMU
        whose communication point is t_n steps over its own communication step.

        ``first``: finish a step whose first ``first`` FMUs of the stepping plan have been
        stepped already (by :mod:`orchestrator.step_kernel`)."""
        if h != self._h:
            self._build_plans(h)
        N0 = self.N0
        G, plan, copies, zget, checks, yget = self._phases[n if n < N0 else
                                                           N0 + (n - N0) % self.P]
        Hflat = self.Hflat
        jacobi = self.jacobi
        if first:
            plan = plan[first:]
        elif jacobi and self.nu:
            _dot(G, Hflat, self.U)
        for (inst, c, set_real, do_step, get_real, u_vr, u_n, u_buf, u_view, Gs, y_vr, y_n,
             ybuf, hc, other, z_now, s) in plan:
            if u_n:
                if not jacobi:
                    _dot(Gs, Hflat, u_view)
                st = set_real(c, u_vr, u_n, u_buf)
                if st > 1:
                    inst.raise_status("fmi2SetReal", st, t)
            if other:
                self._set_other(s, t)
            st = do_step(c, t, hc, 1)
            if st > 1:
                inst.raise_status("fmi2DoStep", st, t)
            if y_n:
                st = get_real(c, y_vr, y_n, ybuf)
                if st > 1:
                    inst.raise_status("fmi2GetReal", st, t + hc)
            if z_now:
                self._get_z(s, t + hc)
        for inst, c, get_real, y_vr, y_n, ybuf, hc, _ in yget:   # posted steps' outputs
            st = get_real(c, y_vr, y_n, ybuf)
            if st > 1:
                inst.raise_status("fmi2GetReal", st, t + hc)
        for dst, src in copies:          # slow FMUs: current sample into the snapshot row
            _copyto(dst, src)
        for s in zget:
            self._get_z(s, t + h)
        # one dot product per written row: NaN/Inf anywhere makes it non-finite
        # (a finite overflow is re-checked element-wise before failing)
        for row, dt in checks:
            v = row.dot(row)
            if not v < INF:
                self._check_finite(row, t + dt)
        self.n_steps_done = n + 1

    def _check_finite(self, row, t):
        bad = np.flatnonzero(~np.isfinite(row))
        if not bad.size:
            return
        j = int(bad[0])
        ring_row = not any(row is r for r in self.rows)
        for s in self.slots:
            if ring_row:
                if not (s.slow and any(row is r for r in s.ring)):
                    continue
                name = self._yvars[s.index][j].name
            else:
                if not s.y_lo <= j < s.y_hi:
                    continue
                name = self._yvars[s.index][j - s.y_lo].name
            var = f"{s.comp.name}.{name}"
            raise SimulationError(f"component '{s.comp.name}' produced a non-finite value "
                                  f"{row[j]} in '{var}' at t={t:.6g}",
                                  component=s.comp.name, variable=var, time=t)


_dot = np.dot
_copyto = np.copyto
