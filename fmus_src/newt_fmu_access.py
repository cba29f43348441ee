"""Compiled attribute accessors of the PythonFMU FMUs' Real get/set (bundled with every FMU
beside ``newt_fmu_base``): a master passes the same few value-reference lists every step, so
each list gets one function whose attribute loads and stores are bytecode, a fraction of the
cost of ``getattr``/``setattr`` calls per variable."""

from __future__ import annotations

import keyword


def getter(names):
    """``obj -> tuple`` of the attributes ``names``, compiled (the snapshot of a step's outputs,
    every variable of an FMU state): :func:`accessor` ``"tuple"``."""
    return accessor("tuple", names)


# a master passes the same few reference lists every step; a host that passes ever new ones
# (one variable at a time, or random) must not grow the tables without bound
CACHE_MAX = 256
# compiled accessors by (kind, names): pure functions of the names, shared by every instance
# (the one module-level table; it holds no instance's values)
_ACCESSORS: dict = {}


def accessor(kind: str, names, conv=None):
    """``get(obj) -> [obj.a, obj.b, ..]`` (kind ``"get"``; ``[conv(obj.a), ..]`` with a
    ``conv``), ``get(obj) -> (obj.a, obj.b, ..)`` (``"tuple"``) or ``set(obj, values)``
    (``obj.a, obj.b, .. = values``, ``"set"``) of the attributes ``names``, compiled once:
    attribute loads and stores in bytecode cost a fraction of ``getattr``/``setattr`` calls (or
    of ``operator.attrgetter``, which looks each name up generically). Names that are not
    identifiers go through ``getattr``/``setattr``."""
    names = tuple(names)
    fn = _ACCESSORS.get((kind, names, conv))
    if fn is not None:
        return fn
    if not all(n.isidentifier() and not keyword.iskeyword(n) for n in names) or not names:
        if kind == "get" and conv is not None:
            def fn(obj, _names=names):
                return [conv(getattr(obj, n)) for n in _names]
        elif kind == "get":
            def fn(obj, _names=names):
                return [getattr(obj, n) for n in _names]
        elif kind == "tuple":
            def fn(obj, _names=names):
                return tuple(getattr(obj, n) for n in _names)
        else:
            def fn(obj, values, _names=names):
                for n, v in zip(_names, values, strict=True):
                    setattr(obj, n, v)
    else:
        attrs = ", ".join(f"obj.{n}" if conv is None else f"conv(obj.{n})" for n in names)
        source = {"get": f"def fn(obj):\n    return [{attrs}]\n",
                  "tuple": f"def fn(obj):\n    return ({attrs},)\n",
                  "set": f"def fn(obj, values):\n    {attrs}, = values\n"}[kind]
        namespace: dict = {}
        exec(compile(source, f"<newt_fmu_base {kind}>", "exec"), {"conv": conv}, namespace)
        fn = namespace["fn"]
    fn.names = names
    return bounded_store(_ACCESSORS, (kind, names, conv), fn)


def bounded_store(table: dict, key, value):
    """Store ``value`` under ``key`` in a per-instance table of at most ``CACHE_MAX`` entries."""
    if len(table) >= CACHE_MAX:
        table.clear()
    table[key] = value
    return value
