"""Out-of-process components: an FMU run in a child process, its FMI calls forwarded.

``simulate(isolate=[...])``, ``--isolate COMPONENT`` (``all``) or the SSD annotation
``org.orchestrator.isolation`` on a component::

    <ssd:Annotations>
      <ssc:Annotation type="org.orchestrator.isolation">
        <Isolation isolated="true" callTimeout="5"/>
      </ssc:Annotation>
    </ssd:Annotations>

An isolated component is an :class:`IsolatedInstance` (FMI 2.0 co-simulation) or an
:class:`IsolatedFMI3Instance` (FMI 3.0 co-simulation): the same object as the in-process
:class:`~orchestrator.fmu_instance.FMUInstance` or
:class:`~orchestrator.fmi3_instance.FMI3Instance` (same extraction, capabilities, logging and
entry points), except that FMPy loads the *isolation proxy* (``_isolate_proxy.c``, the round
trip both versions share, with its FMI 2.0 layer ``_isolate_proxy2.c`` and its FMI 3.0 layer
``_isolate_proxy3.c``) in place of the FMU's binary. The proxy is one C library with
the FMI 2.0 and the FMI 3.0 co-simulation functions: each instance starts the host program
(``_isolate_host.c``, FMI 3.0 calls in ``_isolate_host3.c``), which loads the real binary in a
child process, and forwards every call over shared memory (``_isolate.h``: the same ops, round
trip, crash and timeout handling for both versions; one round trip per macro step for inputs,
doStep and outputs). So the Python loops, the C step kernel and the error-controlled kernel
call it exactly as they call an FMU, and FMU state get/set/free (and serialisation) is
forwarded: an isolated FMU keeps its rollback. FMI 3.0: every scalar type, fmi3DoStep's
out-arguments (eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime);
SetFloat64 is deferred and GetFloat64 prefetched as FMI 2.0's SetReal and GetReal.

A crash of the child (a signal, ``abort()``, ``exit()``) or a call that does not return within
``call_timeout`` seconds (the child is then killed) makes that call return fmi2Fatal; the
master raises :class:`~orchestrator.errors.ComponentCrashError` (exit code 19) naming the
component, the FMI call, the simulation time and the signal, and the run keeps its results up
to the last completed step. SIGINT or SIGTERM while an isolated call waits kills the child
and ends the run as interrupted (the master's handler cannot run before the call returns). The
child never outlives the master (``PR_SET_PDEATHSIG``) and
ignores SIGINT/SIGTERM (the master handles them and frees it).

Build: the proxy and the host are compiled on first use into the step kernel's cache
(:func:`orchestrator.step_kernel.cache_dir`), named by the hash of their sources, the FMI
headers, flags and platform. Linux only (memfd, futex); elsewhere isolation is refused with a
clear message, as is an FMU of a kind the proxy does not forward (FMI 2.0 and 3.0
co-simulation are forwarded, Model Exchange is not; the kind check is
:func:`check_isolatable`).
"""

import ctypes
import hashlib
import math
import os
import platform
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import fmpy
from fmpy.fmi1 import _FMU
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from .errors import (
    ComponentCrashError,
    FMUError,
    SimulationError,
    SimulationInterrupted,
    SSPError,
)
from .fmi3_instance import FMI3_NAMES, FMI3Instance
from .fmu_instance import FMUInstance
from .loader import binary_path
from .step_kernel import cache_dir

ANNOTATION_TYPE = "org.orchestrator.isolation"
ABI = 2
HERE = Path(__file__).resolve().parent
SOURCES = (HERE / "_isolate.h", HERE / "_isolate_proxy.c", HERE / "_isolate_host.c",
           HERE / "_isolate_proxy2.c", HERE / "_isolate_proxy3.c", HERE / "_isolate_host3.c",
           HERE / "_isolate_proxy_me.c", HERE / "_isolate_host_me.c")
CFLAGS = ("-O2", "-std=gnu11", "-Wall")
ALIVE, EXITED, SIGNALLED, TIMED_OUT, INTERRUPTED = range(5)

_STATE = {}


# --------------------------------------------------------------------------- build

def _headers():
    inc = Path(fmpy.__file__).resolve().parent / "c-code"
    for h in ("fmi2Functions.h", "fmi3Functions.h"):
        if not (inc / h).is_file():
            raise FMUError(f"cannot build the isolation proxy: {h} not found in {inc}")
    return inc


def _build_paths(cc, inc):
    key = hashlib.sha256()
    for src in SOURCES:
        key.update(src.read_bytes())
    for h in sorted(inc.glob("fmi[23]*.h")):
        key.update(h.read_bytes())
    key.update(repr((CFLAGS, cc, sys.platform, platform.machine(), ABI)).encode())
    tag = key.hexdigest()[:16]
    return cache_dir() / f"isolate_proxy-{tag}.so", cache_dir() / f"isolate_host-{tag}"


def _compile(cc, inc, target, source, shared):
    """Compile ``source`` into ``target`` atomically (parallel first uses see a whole file)."""
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=target.name + "-", suffix=".tmp", dir=target.parent)
    os.close(fd)
    flags = [*CFLAGS, *(("-shared", "-fPIC") if shared else ()), f"-I{inc}", f"-I{HERE}"]
    try:
        out = subprocess.run([cc, *flags, "-o", tmp, str(source), "-ldl"],
                             capture_output=True, text=True, timeout=120)
        if out.returncode:
            msg = (out.stderr or out.stdout).strip().splitlines()
            raise OSError(f"{cc} failed on {source.name}: {msg[0] if msg else out.returncode}")
        os.chmod(tmp, 0o755)
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def build():
    """``(proxy library path, host program path)``, compiled on first use; FMUError if the
    platform cannot isolate or the build fails."""
    if "paths" in _STATE and all(p.is_file() for p in _STATE["paths"]):
        return _STATE["paths"]      # (else the cache folder was deleted meanwhile: build again)
    if not sys.platform.startswith("linux"):
        raise FMUError(f"isolated components need Linux (memfd, futex); this is {sys.platform}")
    cc = os.environ.get("CC") or "cc"
    inc = _headers()
    proxy, host = _build_paths(cc, inc)
    try:
        if not (proxy.is_file() and host.is_file()):
            if shutil.which(cc) is None:
                raise OSError(f"no C compiler '{cc}' to build the isolation proxy")
            _compile(cc, inc, host, SOURCES[2], shared=False)
            _compile(cc, inc, proxy, SOURCES[1], shared=True)
        lib = ctypes.CDLL(str(proxy))
        if lib.isolate_abi() != ABI:
            raise OSError(f"{proxy} has another ABI")
    except (OSError, subprocess.SubprocessError, AttributeError) as exc:
        raise FMUError(f"cannot build the isolation proxy: {exc}") from None
    lib.isolate_configure.argtypes = [ctypes.c_char_p, ctypes.c_char_p, ctypes.c_double,
                                      ctypes.c_char_p, ctypes.c_char_p]
    lib.isolate_configure.restype = ctypes.c_int
    lib.isolate_failure.argtypes = [ctypes.c_void_p] + [ctypes.POINTER(ctypes.c_int)] * 4 \
        + [ctypes.POINTER(ctypes.c_double)]
    lib.isolate_failure.restype = ctypes.c_int
    lib.isolate_requests.argtypes = [ctypes.c_void_p]
    lib.isolate_requests.restype = ctypes.c_uint
    lib.isolate_async_step.argtypes = [ctypes.c_void_p, ctypes.c_int]
    lib.isolate_async_step.restype = ctypes.c_int
    lib.isolate_step_failed.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_double)]
    lib.isolate_step_failed.restype = ctypes.c_int
    lib.isolate_step_terminated.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_double)]
    lib.isolate_step_terminated.restype = ctypes.c_int
    lib.isolate_failure_sent.argtypes = [ctypes.c_void_p]
    lib.isolate_failure_sent.restype = ctypes.c_int
    for name in ("isolate_op_name", "isolate_op_name3"):
        getattr(lib, name).argtypes = [ctypes.c_int]
        getattr(lib, name).restype = ctypes.c_char_p
    _STATE["paths"] = (proxy, host)
    _STATE["lib"] = lib
    return proxy, host


# --------------------------------------------------------------------------- which components

def check_isolatable(component):
    """FMUError unless the proxy can forward this component's interface (FMI 2.0 or 3.0,
    co-simulation or Model Exchange)."""
    md = component.model_description
    if md.fmiVersion not in ("2.0", "3.0") or (md.coSimulation is None
                                               and md.modelExchange is None):
        raise FMUError(f"component '{component.name}' cannot be isolated: the isolation proxy "
                       f"forwards FMI 2.0 and 3.0 co-simulation and Model Exchange only, this "
                       f"is FMI {md.fmiVersion}", component=component.name)


def ssd_isolation(ssd):
    """``{component: call timeout or None}`` of the components the SSD's
    ``org.orchestrator.isolation`` annotations isolate."""
    out = {}
    for comp in ssd.components.values():
        for kind, el in comp.annotations:
            if kind != ANNOTATION_TYPE:
                continue
            where = f"Component '{comp.name}', Annotation '{ANNOTATION_TYPE}'"
            child = next((c for c in el if c.tag.rpartition("}")[2] == "Isolation"), None)
            if child is None:
                raise SSPError('needs <Isolation isolated="true" [callTimeout="seconds"]/>',
                               file=ssd.path, element=where, component=comp.name)
            flag = (child.get("isolated") or "true").strip().lower()
            if flag not in ("true", "false", "1", "0"):
                raise SSPError(f"isolated={child.get('isolated')!r} must be true or false",
                               file=ssd.path, element=where, component=comp.name)
            raw = child.get("callTimeout")
            timeout = None
            if raw is not None:
                try:
                    timeout = float(raw)
                except ValueError:
                    timeout = math.nan
                if not (timeout > 0 and math.isfinite(timeout)):
                    raise SSPError(f"callTimeout={raw!r} must be a positive number of seconds",
                                   file=ssd.path, element=where, component=comp.name)
            if flag in ("true", "1"):
                out[comp.name] = timeout
    return out


def resolve(system, isolate=None, call_timeout=None):
    """``{component name: call timeout in s or None}`` of the components to isolate: the
    caller's (names or ``'all'``, with ``call_timeout``), else the SSD's annotations.
    Checked before anything is loaded."""
    names = [c.name for c in system.components]
    if isinstance(isolate, str):
        isolate = [isolate]
    given = [str(n).strip() for n in (isolate or ())]
    if call_timeout is not None:
        t = float(call_timeout)
        if not (t > 0 and math.isfinite(t)):
            raise SimulationError(f"call timeout {call_timeout!r} must be a positive number of "
                                  "seconds")
    out = ssd_isolation(system.ssd)
    if "all" in given:
        given = names
    for n in given:
        if n not in names:
            raise SimulationError(f"cannot isolate component '{n}': the system has no such "
                                  f"component (it has {', '.join(names)})", component=n)
        out[n] = out.get(n)
    if call_timeout is not None:
        if not out:
            raise SimulationError("a call timeout needs isolated components (--isolate "
                                  "COMPONENT or all): an in-process FMU call cannot be stopped")
        out = {n: float(call_timeout) for n in out}
    for c in system.components:
        if c.name in out:
            check_isolatable(c)
    if out:
        build()
    return {n: out[n] for n in names if n in out}


# --------------------------------------------------------------------------- the instance

class _Isolated:
    """What every isolated component class adds to its in-process class (the mixin before it
    in the bases): the proxy configured before instantiation, the child's crash reports, the
    round-trip count, the close that only ends a crashed child.

    ``call_timeout``: seconds an FMI call may take before the child is killed (None: no limit;
    a crash is detected either way)."""

    isolated = True

    def __init__(self, name, fmu_path, model_description, cache=None, sha256=None,
                 call_timeout=None, **kw):
        self.call_timeout = call_timeout
        self._proxy, self._host = build()
        super().__init__(name, fmu_path, model_description, cache=cache, sha256=sha256, **kw)

    def _real_library(self, md):
        """The FMU's own binary (the child loads it), FMUError if it has none here."""
        path = Path(self._tmp) / binary_path(md)
        if not path.is_file():
            plat = fmpy.platform_tuple if md.fmiVersion.startswith("3.") else fmpy.platform
            raise FMUError(f"no binary {path.name} for {plat}", component=self.name)
        return path

    def instantiate(self, logging_on=True):
        _STATE["lib"].isolate_clear_interrupt()
        preload, path = _embedded_python(self.md)
        if _STATE["lib"].isolate_configure(str(self._host).encode(),
                                           str(self.real_library).encode(),
                                           float(self.call_timeout or 0.0), preload.encode(),
                                           path.encode()):
            raise FMUError(f"component '{self.name}': paths too long for the isolation proxy",
                           component=self.name)
        super().instantiate(logging_on)

    def failure(self):
        """``None`` while the child lives, else ``(how, code, call, time, pid)``."""
        if not self.instantiated or self.component is None:
            return None
        how, code, op, pid = (ctypes.c_int() for _ in range(4))
        t = ctypes.c_double()
        _STATE["lib"].isolate_failure(self.component, ctypes.byref(how), ctypes.byref(code),
                                      ctypes.byref(op), ctypes.byref(pid), ctypes.byref(t))
        if how.value == ALIVE:
            return None
        call = self._op_name(op.value)
        return how.value, code.value, call, (t.value if math.isfinite(t.value) else None), \
            pid.value

    def _post_steps(self):
        """From now on doStep returns as soon as it is posted: the child steps while the
        master steps the other components, and the next call (the master's get of the
        outputs, after the others) collects the answer; a failed step is reported by that
        call as the step's failure (:meth:`raise_status`), an FMI 3.0 step's
        terminateSimulation as the step's too. For a master that calls nothing of this
        component between its doStep and its outputs but other components (the Jacobi plans,
        ``Master._build_plans``). ``ORCHESTRATOR_ISOLATE_POST_STEPS=0`` keeps every step
        waited for (to measure the difference)."""
        if self.instantiated and os.environ.get("ORCHESTRATOR_ISOLATE_POST_STEPS") != "0":
            _STATE["lib"].isolate_async_step(self.component, 1)

    def requests(self):
        """Round trips to the child so far (a macro step of inputs, doStep and outputs is
        one)."""
        return _STATE["lib"].isolate_requests(self.component) if self.instantiated else 0

    def _op_name(self, op):
        """The FMI function of a channel op (in crash reports)."""
        return _STATE["lib"].isolate_op_name(op).decode()

    def raise_status(self, fname, status, time=None):
        lib = _STATE["lib"]
        info = self.failure() if status == 4 else None
        if info is None:
            step_t = ctypes.c_double()
            op = lib.isolate_step_failed(self.component, ctypes.byref(step_t)) \
                if self.instantiated else -1
            if op >= 0:   # a step posted without waiting failed: the call after it said so
                fname, time = self._op_name(op), step_t.value
                last = ctypes.c_double()
                if lib.isolate_step_terminated(self.component, ctypes.byref(last)):
                    # an FMI 3.0 step that asked to end the simulation (raise_status of
                    # FMUInstance then ends the run as the in-process step would)
                    self.terminated_at = last.value if math.isfinite(last.value) else time
            return super().raise_status(fname, status, time)
        how, code, call, t, pid = info
        sent = lib.isolate_failure_sent(self.component)
        if sent >= 0:     # it died in a step posted without waiting, collected by fname
            fname = self._op_name(sent)
        self.failed_status = "fatal"
        if t is None:
            t = self.time if time is None else time
        if how == INTERRUPTED:
            raise SimulationInterrupted(
                f"interrupted by {_signal_name(code)} while component '{self.name}' was in "
                f"{call} (its isolated process was killed)", component=self.name, time=t)
        where = call if call == fname else f"{call} (sent with {fname})"
        at = f" at t={t:.6g}" if t is not None else ""
        if how == TIMED_OUT:
            cause = (f"did not return within {self.call_timeout:g} s (call timeout); the "
                     f"isolated process (pid {pid}) was killed")
            sig = "SIGKILL"
        elif how == SIGNALLED:
            sig = _signal_name(code)
            desc = signal.strsignal(code) if hasattr(signal, "strsignal") else None
            cause = f"the isolated process (pid {pid}) was killed by {sig}" \
                + (f" ({desc})" if desc else "")
        else:
            sig = None
            cause = f"the isolated process (pid {pid}) exited with status {code}"
        text = (f"component '{self.name}' {'hung' if how == TIMED_OUT else 'crashed'} in "
                f"{where}{at}: {cause}")
        raise ComponentCrashError(text, component=self.name, time=t, status="fatal",
                                  call=call, signal=sig,
                                  cause="timeout" if how == TIMED_OUT else
                                  "signal" if how == SIGNALLED else "exit")

    def close(self, terminate=True):
        """Terminate (if allowed) and free: the proxy frees the FMU in the child, or, after a
        crash or fmi2Fatal, only ends the child; its own library is then unloaded as well."""
        try:
            if self.instantiated:
                if terminate and self.failed_status is None:
                    try:
                        self.terminate()
                    except FMUError:
                        pass
                self._free_instance()
            if self.fmu is not None:
                self.fmu.freeLibrary()
        finally:
            self.instantiated = False
            self.fmu = None
            self._cleanup(reuse=self.failed_status is None)


class IsolatedInstance(_Isolated, FMUInstance):
    """An isolated FMI 2.0 co-simulation component: the in-process
    :class:`~orchestrator.fmu_instance.FMUInstance` with the proxy loaded in place of the
    FMU's binary."""

    def post_steps(self):
        """Post every fmi2DoStep without waiting (:meth:`_Isolated._post_steps`)."""
        self._post_steps()

    def _slave(self, md):
        self.real_library = self._real_library(md)
        return FMU2Slave(guid=md.guid, unzipDirectory=self._tmp,
                         modelIdentifier=md.coSimulation.modelIdentifier,
                         instanceName=self.name, libraryPath=str(self._proxy))


class IsolatedFMI3Instance(_Isolated, FMI3Instance):
    """An isolated FMI 3.0 co-simulation component: the in-process
    :class:`~orchestrator.fmi3_instance.FMI3Instance` with the proxy's FMI 3.0 functions
    loaded in place of the FMU's binary."""

    def _slave(self, md):
        self.real_library = self._real_library(md)
        return _ProxyFMU3Slave(self._proxy, guid=md.guid, unzipDirectory=self._tmp,
                               modelIdentifier=md.coSimulation.modelIdentifier,
                               instanceName=self.name)

    def post_steps(self):
        """Post every fmi3DoStep without waiting (:meth:`_Isolated._post_steps`), unless the
        FMU may return early: an early return is continued here, from its
        lastSuccessfulTime, so such a step is waited for."""
        if not self.capabilities.early_return:
            self._post_steps()

    def _op_name(self, op):
        return _STATE["lib"].isolate_op_name3(op).decode()

    def raise_status(self, fname, status, time=None):
        return super().raise_status(FMI3_NAMES.get(fname, fname), status, time)


def isolated_class(md):
    """The isolated component class of a model description :func:`check_isolatable` let
    through."""
    if md.coSimulation is None:
        from .isolation_me import IsolatedModelExchangeInstance  # loads CVode: on demand
        return IsolatedModelExchangeInstance
    return IsolatedFMI3Instance if md.fmiVersion.startswith("3.") else IsolatedInstance


class _ProxyLibrary(_FMU):
    """Loads the isolation proxy: FMPy's FMI 3.0 base class derives the library's path from
    the FMU's folder and passes it on to here."""

    def __init__(self, **kwargs):
        kwargs["libraryPath"] = self.proxy_path
        super().__init__(**kwargs)


class _ProxyFMU3Slave(FMU3Slave, _ProxyLibrary):
    """FMPy's FMU3Slave over the isolation proxy (MRO: FMU3Slave, _FMU3, _ProxyLibrary,
    _FMU)."""

    def __init__(self, proxy, **kwargs):
        self.proxy_path = str(proxy)
        super().__init__(**kwargs)


def _embedded_python(md):
    """``(libpython, module path)`` for an FMU that embeds the Python interpreter and expects
    its host to have loaded it (PythonFMU's binaries: the master is a Python process, the
    isolation host is not), else ``('', '')``. FMUError if this Python has no shared library."""
    if "pythonfmu" not in (md.generationTool or "").lower():
        return "", ""
    import sysconfig
    lib = Path(sysconfig.get_config_var("LIBDIR") or "") / \
        (sysconfig.get_config_var("LDLIBRARY") or "")
    if not (sysconfig.get_config_var("Py_ENABLE_SHARED") and lib.is_file()):
        raise FMUError(f"a PythonFMU FMU ({md.modelName}) can be isolated only with a Python "
                       "built as a shared library (Py_ENABLE_SHARED); this one is static")
    return str(lib), os.pathsep.join(_module_path())


def _module_path():
    """This process's ``sys.path``, each folder once and only those that still exist (an
    embedding FMU adds its resources folder on every instantiation, and the folders of FMUs
    already freed are gone; a zip archive on the path stays)."""
    seen, out = set(), []
    for p in sys.path:
        if p and p not in seen and os.path.exists(p):
            seen.add(p)
            out.append(p)
    return out


def _signal_name(code):
    try:
        return signal.Signals(code).name
    except ValueError:
        return f"signal {code}"
