"""Which kind of component an FMU is, what it can do, and the one factory that loads it.

The kind (:data:`orchestrator.component.KINDS`) and the :class:`~orchestrator.component.
Capabilities` come from the model description alone, before anything is loaded
(:func:`kind_of`, :func:`capabilities_of`); :func:`check_loadable` refuses, also before
loading, what no component class here can run (naming the variable at fault);
:func:`instantiate` is the one place that maps a kind to its class. The algorithms ask the
capabilities, never the FMI version.

An FMU with both interfaces is loaded as co-simulation (its own solver, the exporter's choice).
"""

from pathlib import Path

import fmpy

from .component import FMI2_CS, FMI2_ME, FMI3_CS, FMI3_ME, Capabilities
from .errors import FMUError

FMI_VERSIONS = ("2.0", "3.0")

# SSP 1.0 connector type (ssc:Real, ...) of every FMI scalar type: the type the system checks
# connections, parameters and records by; the FMI type stays on the variable (``fmi_type``)
SSP_TYPES = {
    "Real": "Real", "Integer": "Integer", "Boolean": "Boolean", "String": "String",
    "Enumeration": "Enumeration",
    "Float32": "Real", "Float64": "Real",
    "Int8": "Integer", "UInt8": "Integer", "Int16": "Integer", "UInt16": "Integer",
    "Int32": "Integer", "UInt32": "Integer", "Int64": "Integer", "UInt64": "Integer",
    "Binary": "Binary",
}
# value range of the FMI 3.0 integer types (an out-of-range parameter is refused, not wrapped)
INT_RANGES = {
    "Int8": (-2**7, 2**7 - 1), "UInt8": (0, 2**8 - 1), "Int16": (-2**15, 2**15 - 1),
    "UInt16": (0, 2**16 - 1), "Int32": (-2**31, 2**31 - 1), "UInt32": (0, 2**32 - 1),
    "Int64": (-2**63, 2**63 - 1), "UInt64": (0, 2**64 - 1), "Integer": (-2**31, 2**31 - 1),
}


def kind_of(md):
    """The component kind of a checked model description (co-simulation preferred)."""
    v3 = md.fmiVersion.startswith("3.")
    if md.coSimulation is not None:
        return FMI3_CS if v3 else FMI2_CS
    if md.modelExchange is not None:
        return FMI3_ME if v3 else FMI2_ME
    return None


def interface(md):
    """The model description's interface element of the kind loaded (CoSimulation or
    ModelExchange), or None."""
    return md.coSimulation if md.coSimulation is not None else md.modelExchange


def capabilities_of(md):
    """:class:`Capabilities` from the model description (nothing loaded).

    Co-simulation: rollback = ``canGetAndSetFMUstate``, variable step =
    ``canHandleVariableCommunicationStepSize``, input interpolation = ``canInterpolateInputs``,
    early return = ``mightReturnEarlyFromDoStep`` (FMI 3.0). C entry points with the FMI 2.0
    signatures: FMI 2.0 only (an FMI 3.0 component is stepped by the Python loops through
    its adapter, :mod:`orchestrator.fmi3_instance`)."""
    kind = kind_of(md)
    cs = md.coSimulation
    if kind in (FMI2_CS, FMI3_CS):
        return Capabilities(kind=kind, rollback=bool(cs.canGetAndSetFMUstate),
                            variable_step=bool(cs.canHandleVariableCommunicationStepSize),
                            interpolates_inputs=bool(cs.canInterpolateInputs),
                            early_return=bool(getattr(cs, "mightReturnEarlyFromDoStep", False)),
                            c_entry_points=kind == FMI2_CS)
    me = md.modelExchange
    # Model Exchange: the master integrates it; its class (hooked into instantiate) may
    # declare more once loaded
    return Capabilities(kind=kind, rollback=bool(me.canGetAndSetFMUstate), variable_step=True,
                        c_entry_points=False)


def binary_path(md):
    """Archive member of this platform's shared library of the interface loaded."""
    plat = fmpy.platform_tuple if md.fmiVersion.startswith("3.") else fmpy.platform
    return f"binaries/{plat}/{interface(md).modelIdentifier}{fmpy.sharedLibraryExtension}"


def check_loadable(md, shown, name):
    """Refuse, before loading, what no component class can run: another FMI version, a kind
    without a class yet, arrays and clocks (FMUError naming the file, component, variable)."""
    if md.fmiVersion not in FMI_VERSIONS:
        raise FMUError(f"FMI version {md.fmiVersion!r} is not supported (FMI 2.0 or 3.0 "
                       "required)", file=shown, component=name)
    kind = kind_of(md)
    if kind is None:
        raise FMUError("FMU declares neither <CoSimulation> nor <ModelExchange>",
                       file=shown, component=name)
    for v in md.modelVariables:
        if v.type == "Clock" or getattr(v, "clocks", None):
            raise FMUError(f"variable '{v.name}' is {'a clock' if v.type == 'Clock' else 'clocked'}"
                           " (FMI 3.0 clocks are not supported by this master)", file=shown,
                           component=name, variable=v.name)
        if getattr(v, "dimensions", None):
            raise FMUError(f"variable '{v.name}' is an array ({v.type} with <Dimension>; "
                           "this master connects and sets scalar variables only)",
                           file=shown, component=name, variable=v.name)
        if v.type not in SSP_TYPES:
            raise FMUError(f"variable '{v.name}' has type {v.type}, which this master does "
                           "not support", file=shown, component=name, variable=v.name)


def _fmi2_cs(name, fmu_path, md, cache, sha256):
    from .fmu_instance import FMUInstance
    return FMUInstance(name, fmu_path, md, cache=cache, sha256=sha256)


def _fmi3_cs(name, fmu_path, md, cache, sha256):
    from .fmi3_instance import FMI3Instance
    return FMI3Instance(name, fmu_path, md, cache=cache, sha256=sha256)


def _me(name, fmu_path, md, cache, sha256, tolerance=None):
    from .model_exchange import ModelExchangeInstance
    return ModelExchangeInstance(name, fmu_path, md, cache=cache, sha256=sha256,
                                 tolerance=tolerance)


# the component class of every kind this master runs
CLASSES = {FMI2_CS: _fmi2_cs, FMI3_CS: _fmi3_cs, FMI2_ME: _me, FMI3_ME: _me}


def instantiate(component, cache=None, isolate=None, integrator_tolerance=None):
    """Load one checked :class:`~orchestrator.system.ComponentModel` as the instance of its
    kind (not yet instantiated in the FMI sense: :meth:`instantiate` is called next).

    ``isolate``: ``{component name: call timeout or None}`` of the components to run in a
    child process (:mod:`orchestrator.isolation`, which refused other kinds before anything was
    loaded); ``integrator_tolerance``: the Model Exchange components' integrator tolerance, one
    float or ``{name: float}`` (:mod:`orchestrator.me_settings`)."""
    name, path, md = component.name, Path(component.fmu_path), component.model_description
    kind = component.capabilities.kind
    me = {}
    if kind in (FMI2_ME, FMI3_ME):
        tol = integrator_tolerance
        me["tolerance"] = tol.get(name) if isinstance(tol, dict) else tol
    if isolate and name in isolate:
        from .isolation import isolated_class
        return isolated_class(md)(name, path, md, cache=cache, sha256=component.sha256,
                                  call_timeout=isolate[name], **me)
    if me:
        return _me(name, path, md, cache, component.sha256, me["tolerance"])
    return CLASSES[kind](name, path, md, cache, component.sha256)
