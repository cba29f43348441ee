"""What many runs of the same SSP in one process can share (:class:`RunCache`).

A study runs one SSP hundreds or thousands of times per worker process, each run with other
parameter values. Beyond the extracted folders of :class:`~orchestrator.cache.ExtractionCache`
(which it is), a :class:`RunCache` keeps between the runs of its process:

* **the checked system** of each extracted SSP and parameter set: the SSD parsed and
  schema-checked, every FMU's model description read and checked, connections and units
  resolved, the SSD's and the parameter set's values applied. A run's overrides are applied
  to a copy of it (:func:`~orchestrator.system.with_overrides`, the same checks as
  :func:`~orchestrator.system.load_system`);
* **the loaded, instantiated FMUs**: at the end of a run that went well a co-simulation FMU is
  terminated and reset (:meth:`~orchestrator.fmu_instance.FMUInstance.reset`: ``fmi2Reset`` /
  ``fmi3Reset``, a new instance from the loaded library if it has structural parameters) and
  waits, library loaded and folder leased, for the next run of the same FMU file under the
  same component name;
* **the fixed-step master's compiled plans** (:class:`~orchestrator.algorithms.Master`: the
  stepping order, the buffer layout, the gain matrices, the per-phase plans and the C step
  kernel's program), kept for the next run of the same structure (:func:`plan_key`: the
  components' FMUs, the connections with their gains, the recorded variables, the algorithm,
  the extrapolation order and the step multiples) over the very same kept instances (their
  handles and entry points unchanged); :meth:`~orchestrator.algorithms.Master.reset` then
  zeroes every value buffer as in a new master.

Rules that keep a run identical to a run in a fresh process (tested to the bit):

* a system is kept only for an archive leased from this cache (its folder is checked unchanged
  at every lease) and, for a parameter set file outside the archive, its size and mtime;
* an FMU goes back into the pool only if its run ended without an error, without an FMU asking
  to end the run, without being abandoned, and its reset succeeded; otherwise it is freed and
  its library unloaded as without the cache (``close``), and the next run loads it anew. A
  failed run therefore never hands a used instance on;
* components in child processes (:mod:`orchestrator.isolation`) and Model Exchange components
  (their integrator is per run) are never pooled;
* a plan is kept only over instances that are all pooled, and a run with input manipulators
  (Python callables bound into the plan) keeps none; a failed run's instances are freed, so
  the next run has new instances and builds its plan anew;
* every run re-applies all parameter values (SSD, parameter set, overrides) after the reset, as
  in a fresh instance.

Like its base class, not thread-safe: one per process (or thread) running one run at a time.
"""

from pathlib import Path

from .cache import ExtractionCache
from .component import FMI2_CS, FMI3_CS

__all__ = ["RunCache", "take_instance", "give_back", "plan_key", "kept_master"]

_POOLED_KINDS = (FMI2_CS, FMI3_CS)


class RunCache(ExtractionCache):
    """An :class:`~orchestrator.cache.ExtractionCache` that also keeps checked systems and
    loaded FMU instances between the runs of one process (module docstring).

    Attributes
    ----------
    system_reuses, instance_reuses, plan_reuses : int
        How many runs took a kept system, how many components a kept instance (which also
        counts as a reuse of its extracted folder in ``reuses``), how many runs a kept master
        (:func:`kept_master`).
    """

    def __init__(self, root=None):
        super().__init__(root)
        self._systems = {}    # (folder, sha256, parameter set key) -> (ssd, System)
        self._idle = {}       # (component name, FMU sha256, kind) -> [instance, ...]
        self._plans = {}      # plan_key -> (instances, their handles, Master)
        self.system_reuses = 0
        self.instance_reuses = 0
        self.plan_reuses = 0

    # ------------------------------------------------------------------ systems

    def system(self, pkg, parameter_set, load):
        """``(ssd, system)`` of an opened package and parameter set without overrides:
        kept from an earlier run of this process, or ``load()`` (kept when it may be)."""
        key = _system_key(pkg, parameter_set) if getattr(pkg, "_cache", None) is self else None
        if key is not None and key in self._systems:
            self.system_reuses += 1
            return self._systems[key]
        got = load()
        if key is not None:
            # an older folder of the same archive was deleted (changed): forget its systems
            for k in [k for k in self._systems if k[1] == key[1] and k[0] != key[0]]:
                del self._systems[k]
            self._systems[key] = got
        return got

    # ------------------------------------------------------------------ instances

    def take(self, component):
        """A kept, reset instance of this component's FMU, or None."""
        idle = self._idle.get(_instance_key(component))
        if not idle:
            return None
        self.instance_reuses += 1
        self.reuses += 1         # its extracted folder is reused with it
        return idle.pop()

    def keep(self, component_key, inst):
        self._idle.setdefault(component_key, []).append(inst)

    def close(self):
        """Free every kept instance (library unloaded, folder given back), then delete the
        folders as :meth:`ExtractionCache.close`."""
        idle, self._idle = self._idle, {}
        self._systems.clear()
        self._plans.clear()
        for insts in idle.values():
            for inst in insts:
                _close(inst, terminate=False)
        super().close()


    # ------------------------------------------------------------------ plans

    def master(self, key, instances, build):
        """The master of a run: the kept one for ``key`` if it was built over these very
        instances (same objects, same handles and entry points), reset; else ``build()``,
        kept for the next run when ``key`` is not None and every instance is pooled."""
        handles = [_handles(inst) for inst in instances]
        got = self._plans.get(key) if key is not None else None
        if (got is not None and len(got[0]) == len(instances)
                and all(a is b for a, b in zip(got[0], instances, strict=True))
                and all(_same(a, b) for a, b in zip(got[1], handles, strict=True))):
            self.plan_reuses += 1
            got[2].reset()
            return got[2]
        self._plans.pop(key, None)       # built over instances freed since: forget it
        master = build()
        if key is not None and all(getattr(i, "pool_key", None) is not None
                                   for i in instances):
            self._plans[key] = (tuple(instances), handles, master)
        return master


_ENTRY_POINTS = ("c_set_real", "c_get_real", "c_do_step", "c_set_integer", "c_get_integer",
                 "c_set_boolean", "c_get_boolean")


def _handles(inst):
    c = inst.component
    return (getattr(c, "value", c), *(getattr(inst, n, None) for n in _ENTRY_POINTS))


def _same(a, b):
    return a[0] == b[0] and all(x is y for x, y in zip(a[1:], b[1:], strict=True))


def plan_key(system, recorded, sources, *settings):
    """Everything a fixed-step master's plans are made of (None: not to be kept): the
    components' FMUs, every connection (ends, value references, type, gain, offset), the
    recorded variables and ``settings`` (algorithm, extrapolation, step multiples). Parameter
    values are not in it: they are set into the instances, never into the plans."""
    if sources:
        return None
    comps = tuple((c.name, c.sha256, c.capabilities.kind) for c in system.components)
    links = tuple((lk.src, lk.src_var.name, lk.src_var.valueReference, lk.dst,
                   lk.dst_var.name, lk.dst_var.valueReference, lk.type, lk.gain, lk.offset)
                  for lk in system.links)
    rec = tuple((ci, v.name, v.type, v.valueReference) for ci, v in recorded)
    return (comps, links, rec, tuple(tuple(x) if isinstance(x, list) else x
                                     for x in settings))


def kept_master(cache, key, instances, build):
    """:meth:`RunCache.master` when ``cache`` is a :class:`RunCache`, else ``build()``."""
    if isinstance(cache, RunCache) and not cache.closed:
        return cache.master(key, instances, build)
    return build()


def _system_key(pkg, parameter_set):
    if parameter_set is None:
        ps = None
    else:
        p = Path(parameter_set)
        try:
            st = p.stat() if p.suffix == ".ssv" and p.is_file() else None
        except OSError:
            st = None
        ps = (str(p.resolve()), st.st_size, st.st_mtime_ns) if st is not None else str(p)
    return (str(pkg.root), pkg.sha256, ps)


def _instance_key(component):
    return (component.name, component.sha256, component.capabilities.kind)


def _close(inst, terminate):
    import logging

    try:
        inst.close(terminate=terminate)
    except Exception as exc:   # freeing must not mask the run's own result
        logging.getLogger("orchestrator").error("freeing component '%s' failed: %s",
                                                inst.name, exc)


def take_instance(component, cache, isolate=None, integrator_tolerance=None, load=None):
    """The instance of ``component`` for a run: a kept one from a :class:`RunCache`
    (instantiated already), else a new one from ``load`` (default: the one component factory,
    :func:`orchestrator.loader.instantiate`; not yet instantiated)."""
    if load is None:
        from .loader import instantiate as load

    pooled = (isinstance(cache, RunCache) and not (isolate and component.name in isolate)
              and component.capabilities.kind in _POOLED_KINDS)
    inst = cache.take(component) if pooled else None
    if inst is None:
        inst = load(component, cache=cache, isolate=isolate,
                    integrator_tolerance=integrator_tolerance)
        inst.pool_key = _instance_key(component) if pooled else None
    return inst


def give_back(inst, cache, clean, failed=False):
    """End ``inst``'s part in a run. ``clean``: the run ended well (no error, no FMU asked
    to end it, not abandoned); then a pooled instance is terminated, reset and kept in the
    :class:`RunCache`. Otherwise, or if terminate or reset fail, it is closed as without a
    cache (``terminate`` unless ``failed`` and the instance itself failed)."""
    key = getattr(inst, "pool_key", None)
    if (clean and key is not None and isinstance(cache, RunCache) and not cache.closed
            and inst.instantiated and inst.failed_status is None):
        try:
            inst.terminate()
            inst.reset()
        except Exception:  # noqa: BLE001 - a refused reset: free it as without the cache
            _close(inst, terminate=False)
            return
        cache.keep(key, inst)
        return
    _close(inst, terminate=not failed or inst.failed_status is None)
