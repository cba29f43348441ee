"""The step-size controller of the error-controlled algorithm, written once.

Its decisions (the step actually taken, the growth factor, accept or reject, the minimum-step
floor, the retry after a discard, the cap after it) are the functions below, in a small subset
of Python (float arguments, assignments, ``if``, ``min``/``max``/``abs``, ``math.floor``,
``math.log2``, ``round``, ``**``, the upper-case constants of this module). The Python loop of
:class:`~orchestrator.adaptive_master.AdaptiveMaster` calls them; :func:`c_source` translates
the same functions into C, which the adaptive kernel (``_adaptive_kernel.c``) is compiled with
(:mod:`orchestrator.adaptive_kernel`). A change to the controller is a change here, and both
run it with the same operations in the same order, hence the same bits (the kernel is built
with ``-ffp-contract=off``; ``round`` becomes ``nearbyint``, which rounds half to even as
Python does).

A quantum ``q`` of 0 means none (no component with its own rate).
"""

import ast
import math
from pathlib import Path

#: The controller's constants: the next step is ``H * clip(SAFETY * E^(-1/p), SHRINK, GROW)``
#: for an estimated error ``E`` of order ``p`` (docs/orchestrator.md).
SAFETY, SHRINK, GROW = 0.9, 0.2, 2.0
#: Steps below the maximum are rounded down to a ladder of LADDER steps per octave above the
#: minimum step: FMUs that cache per step size (matrix exponentials) see a few dozen distinct
#: steps, not a new one every step.
LADDER = 2
#: A step that an FMU discarded is retried at 1 / DISCARD_SHRINK of it; the steps after it
#: grow back by at most CAP_GROWTH a step.
DISCARD_SHRINK, CAP_GROWTH = 4, 1.1
#: Relative slack of "at the minimum step" (a step rounded onto the ladder or the quantum).
AT_MIN_SLACK, AT_QUANTUM_SLACK = 1e-9, 1e-6
#: Relative slack of "at the stop time", and of the ladder's rounding.
END_SLACK, LADDER_SLACK = 1e-12, 1e-9


def fit_step(t: float, H: float, t1: float, min_step: float, max_step: float,
             q: float) -> float:
    """The step actually taken from ``t``: within the limits, on the ladder, a whole number of
    the quantum ``q``, ending exactly at ``t1`` without leaving a sliver shorter than the
    minimum step."""
    H = min(max(H, min_step), max_step)
    if H < max_step:
        j = math.floor(LADDER * math.log2(H / min_step) + LADDER_SLACK)
        H = min_step * 2.0 ** (j / LADDER)
    if q > 0:
        H = max(q, math.floor(H / q + LADDER_SLACK) * q)
    rest = t1 - t
    if H >= rest - END_SLACK * max(1.0, abs(t1)):
        return rest
    if rest - H < min_step:
        H = rest / 2
        if q > 0:
            H = max(q, round(H / q) * q)
    return H


def error_order(feeds_limiting: int, m: float) -> float:
    """Order of the estimated error: 1 when the limiting input is fed straight through to an
    output (its error reaches the outputs as it is), else the ``m`` samples the step's input
    polynomials use."""
    if feeds_limiting:
        return 1.0
    return m


def step_factor(control: bool, E: float, order: float) -> float:
    """The factor from this step to the next for an estimated error ``E`` (x tolerance);
    1 without a tolerance (``control`` false: iterative coupling at a fixed step)."""
    if not control:
        return 1.0
    if E > 0:
        fac = SAFETY * E ** (-1.0 / order)
    else:
        fac = GROW
    return min(max(fac, SHRINK), GROW)


def at_min_step(H: float, min_step: float, q: float) -> bool:
    """The step cannot shrink further (the minimum step, or the quantum)."""
    return H <= min_step * (1 + AT_MIN_SLACK) or (q > 0 and H <= q * (1 + AT_QUANTUM_SLACK))


def rejects(control: bool, E: float, at_min: bool, rollback: bool) -> bool:
    """A step over the tolerance is redone, shorter, when the components can roll back and
    the step can still shrink; else it is kept (and marked). ``control``: a tolerance is
    set."""
    return control and E > 1 and rollback and not at_min


def over_tolerance_run(run: int, control: bool, E: float, at_min: bool) -> int:
    """Steps in a row kept over the tolerance at the minimum step, after this one (a kept step
    over the tolerance above the minimum step, without rollback, starts the count anew)."""
    if control and E > 1 and at_min:
        return run + 1
    return 0


def discard_retry(H: float) -> float:
    """The step to retry with after an FMU discarded a step of ``H`` (then fitted)."""
    return H / DISCARD_SHRINK


def next_step(H: float, fac: float, cap: float) -> float:
    """The next step from this one's factor, below the cap after a discard (``cap`` 0:
    none)."""
    H = H * fac
    if cap > 0:
        H = min(H, cap)
    return H


def next_cap(cap: float) -> float:
    """The cap of the step after this one (``cap`` 0: none)."""
    if cap > 0:
        return cap * CAP_GROWTH
    return cap


FUNCTIONS = (fit_step, error_order, step_factor, at_min_step, rejects, over_tolerance_run,
             discard_retry, next_step, next_cap)

# --------------------------------------------------------------------------- C translation

_CTYPES = {"float": "double", "bool": "int", "int": "int64_t"}
_CALLS = {"min": "ctl_min", "max": "ctl_max", "abs": "fabs", "round": "nearbyint",
          "math.floor": "floor", "math.log2": "log2"}
_BINOPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}
_CMPOPS = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "==",
           ast.NotEq: "!="}


class _C:
    """The translation of one function; refuses whatever is outside the subset."""

    def __init__(self, fn, constants):
        self.fn, self.constants = fn, constants
        self.where = fn.name

    def fail(self, node, what):
        raise ValueError(f"controller.{self.where}, line {getattr(node, 'lineno', '?')}: "
                         f"{what} cannot be translated to C")

    def expr(self, e):
        if isinstance(e, ast.Constant) and isinstance(e.value, (int, float)) \
                and not isinstance(e.value, bool):
            return repr(e.value)
        if isinstance(e, ast.Name):
            if e.id in self.constants:
                return repr(self.constants[e.id])
            return e.id
        if isinstance(e, ast.BinOp):
            a, b = self.expr(e.left), self.expr(e.right)
            if isinstance(e.op, ast.Pow):
                return f"pow({a}, {b})"
            if isinstance(e.op, ast.Div):          # Python's / is a float division
                return f"((double)({a}) / {b})"
            if type(e.op) not in _BINOPS:
                self.fail(e, type(e.op).__name__)
            return f"({a} {_BINOPS[type(e.op)]} {b})"
        if isinstance(e, ast.UnaryOp):
            if isinstance(e.op, ast.USub):
                return f"(-{self.expr(e.operand)})"
            if isinstance(e.op, ast.Not):
                return f"(!{self.expr(e.operand)})"
            self.fail(e, type(e.op).__name__)
        if isinstance(e, ast.BoolOp):
            op = " && " if isinstance(e.op, ast.And) else " || "
            return "(" + op.join(self.expr(v) for v in e.values) + ")"
        if isinstance(e, ast.Compare):
            if len(e.ops) != 1 or type(e.ops[0]) not in _CMPOPS:
                self.fail(e, "a chained comparison")
            return f"({self.expr(e.left)} {_CMPOPS[type(e.ops[0])]} " \
                   f"{self.expr(e.comparators[0])})"
        if isinstance(e, ast.Call) and not e.keywords:
            name = ast.unparse(e.func)
            if name not in _CALLS:
                self.fail(e, f"a call of {name}")
            return f"{_CALLS[name]}({', '.join(self.expr(a) for a in e.args)})"
        self.fail(e, type(e).__name__)

    def body(self, stmts, indent, declared):
        out = []
        pad = "    " * indent
        for s in stmts:
            if isinstance(s, ast.Expr) and isinstance(s.value, ast.Constant):
                continue                                  # the docstring
            if isinstance(s, ast.Assign) and len(s.targets) == 1 \
                    and isinstance(s.targets[0], ast.Name):
                name = s.targets[0].id
                decl = "" if name in declared else "double "
                declared.add(name)
                out.append(f"{pad}{decl}{name} = {self.expr(s.value)};")
            elif isinstance(s, ast.Return):
                out.append(f"{pad}return {self.expr(s.value)};")
            elif isinstance(s, ast.If):
                out.append(f"{pad}if ({self.expr(s.test)}) {{")
                out += self.body(s.body, indent + 1, declared)
                if s.orelse:
                    out.append(f"{pad}}} else {{")
                    out += self.body(s.orelse, indent + 1, declared)
                out.append(f"{pad}}}")
            else:
                self.fail(s, type(s).__name__)
        return out

    def function(self):
        fn = self.fn
        args, declared = [], set()
        for a in fn.args.args:
            args.append(f"{_CTYPES[ast.unparse(a.annotation)]} {a.arg}")
            declared.add(a.arg)
        ret = _CTYPES[ast.unparse(fn.returns)]
        # locals that are first assigned inside a branch are declared at the top
        assigned = [n.targets[0].id for n in ast.walk(fn) if isinstance(n, ast.Assign)]
        head = [f"    double {n};" for n in dict.fromkeys(assigned) if n not in declared]
        declared.update(assigned)
        lines = [f"static inline {ret} ctl_{fn.name}({', '.join(args)})", "{"] + head
        lines += self.body(fn.body, 1, declared)
        return "\n".join(lines + ["}"])


def prelude():
    """``(key, generate)`` for :func:`orchestrator.step_kernel.build_library`: this module's
    source (what the C is made from) and :func:`c_source`."""
    return Path(__file__).read_bytes(), c_source


def c_source():
    """The controller's functions in C (``static inline``, prefixed ``ctl_``), for the
    kernel."""
    tree = ast.parse(Path(__file__).read_text(encoding="utf-8"))
    constants = {k: v for k, v in globals().items()
                 if k.isupper() and isinstance(v, (int, float))}
    wanted = {f.__name__ for f in FUNCTIONS}
    fns = [n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name in wanted]
    parts = ["/* Generated from orchestrator/controller.py by controller.c_source(): edit the",
             " * Python, not this. */",
             "#include <math.h>",
             "#include <stdint.h>",
             "static inline double ctl_min(double a, double b) { return b < a ? b : a; }",
             "static inline double ctl_max(double a, double b) { return b > a ? b : a; }"]
    return "\n".join(parts) + "\n\n" + "\n\n".join(_C(f, constants).function()
                                                  for f in fns) + "\n"
