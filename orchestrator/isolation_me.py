"""Isolated Model Exchange components: the master's Model Exchange instance
(:class:`~orchestrator.model_exchange.ModelExchangeInstance`: CVode and the event handling stay
in the master) over the isolation proxy's Model Exchange functions (``_isolate_proxy_me.c``,
FMI 2.0 and 3.0), the FMU in a child process as for co-simulation (:mod:`orchestrator.isolation`:
the same crash and timeout handling, messages and exit code).

The proxy defers SetTime and SetContinuousStates to the next request, so that one evaluation of
CVode's right-hand side (set time, set states, get derivatives) or root function (... get event
indicators) is one round trip. A module of its own so that the isolation of co-simulation FMUs
does not load CVode.
"""

from fmpy.fmi2 import FMU2Model
from fmpy.fmi3 import FMU3Model

from .isolation import _STATE, _Isolated, _ProxyLibrary
from .model_exchange import ModelExchangeInstance


class IsolatedModelExchangeInstance(_Isolated, ModelExchangeInstance):
    """An isolated Model Exchange component (FMI 2.0 or 3.0): the master's
    :class:`~orchestrator.model_exchange.ModelExchangeInstance` (CVode and the event handling
    stay in the master) over the proxy's Model Exchange functions, which defer SetTime and
    SetContinuousStates so that one right-hand side evaluation is one round trip."""

    def _model(self, md):
        self.real_library = self._real_library(md)
        kw = dict(guid=md.guid, unzipDirectory=self._tmp,
                  modelIdentifier=md.modelExchange.modelIdentifier, instanceName=self.name)
        if self.fmi3:
            return _ProxyFMU3Model(self._proxy, **kw)
        return FMU2Model(libraryPath=str(self._proxy), **kw)

    def _op_name(self, op):
        lib = _STATE["lib"]
        return (lib.isolate_op_name3 if self.fmi3 else lib.isolate_op_name)(op).decode()

    def raise_status(self, fname, status, time=None):
        return super().raise_status(self._name(fname), status, time)

    def _free_instance(self):
        (self.fmu.fmi3FreeInstance if self.fmi3 else self.fmu.fmi2FreeInstance)(self.component)

    def close(self, terminate=True):
        self._free_integrator()
        super().close(terminate)


class _ProxyFMU3Model(FMU3Model, _ProxyLibrary):
    """FMPy's FMU3Model over the isolation proxy (the MRO of :class:`_ProxyFMU3Slave`)."""

    def __init__(self, proxy, **kwargs):
        self.proxy_path = str(proxy)
        super().__init__(**kwargs)
