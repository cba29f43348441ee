"""Dispatch of a study's runs: serially, on a LocalCluster or on an existing Dask cluster."""

from __future__ import annotations

import itertools
import math
import os
import platform
import time

from .application import load_application
from .errors import ClusterError
from .table import STATUS_CRASHED
from .watch import WorkerWatch
from .worker import close_worker_cache, crash_cause, execute_batch, execute_run

#: Dask settings for the LocalCluster's workers. A run is one long CPU-bound task in the
#: worker's compute thread; every wake-up of the worker's other threads takes the GIL from it.
#: Nobody reads the statistical profiler (a 10 ms stack sampler) or the 500 ms system monitor
#: during a sweep, and a 20 ms event-loop tick is far finer than needed for tasks of
#: 0.1-10 s; without them runs are measurably faster in the worker (newt_cosim/bench/sweep.py,
#: docs/benchmarks.md). Memory monitoring and heartbeats keep their defaults.
WORKER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.admin.system-monitor.gil.enabled": False,
    "distributed.admin.tick.interval": "500ms",
}

#: The LocalCluster's scheduler: a run whose worker dies is not retried on other workers (an
#: FMU that segfaults does so again; the row names the cause, see worker.crash_record), and a
#: worker holds only the run it executes, so that a death takes no queued run with it.
SCHEDULER_CONFIG = {
    "distributed.scheduler.allowed-failures": 0,
    "distributed.scheduler.worker-saturation": 1.0,
}

#: how often a run that was only queued on a worker that died is submitted again
REQUEUE = 3


def local_cluster(n_workers: int):
    import logging

    import dask
    from dask.distributed import LocalCluster

    # ":0": the scheduler's HTTP server (and dashboard, if bokeh is installed) on a free port;
    # None would still bind 8787 and warn when two sweeps run on one machine
    # the nannies hand this config to their workers; the scheduler runs in this process
    with dask.config.set({**WORKER_CONFIG, **SCHEDULER_CONFIG}):
        return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                            dashboard_address=":0", silence_logs=logging.ERROR)


def warm_up(application: str) -> str:
    """Import the orchestrator and the application in a worker (Dask ``client.run``), so the
    first run of every worker does not pay the imports inside the sweep; returns the pid."""
    import orchestrator  # noqa: F401

    load_application(application)
    return f"{platform.node()}:{os.getpid()}"


def _connect(scheduler: str, timeout: float):
    from dask.distributed import Client

    try:
        return Client(scheduler, timeout=timeout)
    except (OSError, TimeoutError) as exc:
        raise ClusterError(f"cannot connect to the Dask scheduler at {scheduler} within "
                           f"{timeout:g} s ({exc}); is 'dask scheduler' running there and the "
                           f"port reachable?") from None
    except (ValueError, TypeError) as exc:
        raise ClusterError(f"bad Dask scheduler address {scheduler!r} ({exc}); expected "
                           f"tcp://host:port") from None


def run_tasks(tasks: list[dict], on_result, scheduler: str | None = None,
              max_workers: int | None = None, serial: bool = False, client=None,
              progress: bool = True, connect_timeout: float = 30.0,
              crash_dir: str | None = None, batch_size: int | None = None) -> dict:
    """Execute ``tasks`` with :func:`execute_run` and pass each row to ``on_result``.

    ``serial``: in this process, one after the other. Otherwise a Dask ``client`` (given), a
    scheduler address, or a new LocalCluster of ``max_workers`` (default: CPU count) worker
    processes with one thread each, ``batch_size`` runs per Dask task (default
    :func:`auto_batch_size`; :func:`~.worker.execute_batch`). A worker that dies (e.g. a
    segfault in an FMU) gives a ``crashed`` row for the run it was in; on workers sharing
    this file system (not ``scheduler``) each run keeps a crash record in ``crash_dir`` and
    the row names the component, FMI call, time and signal (:func:`~.worker.crash_cause`),
    the run is not retried (our LocalCluster: :data:`SCHEDULER_CONFIG`), and the batch's
    other runs, and batches that had only been queued on the dead worker, are submitted
    again (:func:`_after_failure`). A cluster left without workers is started anew (our
    LocalCluster) or ends the study (:class:`~.watch.WorkerWatch`). Returns timing info:
    ``cluster_start_s`` (cluster started or connected, workers warmed up by :func:`warm_up`),
    ``run_s``, ``workers``, ``batch_size``, ``worker_restarts``.

    Raises
    ------
    ClusterError
        The scheduler cannot be reached within ``connect_timeout`` s, its address is malformed,
        it has no workers, or the LocalCluster cannot start (no run has started then); or the
        cluster lost every worker for good during the study (the finished runs' rows are
        passed on, the others are not run).
    """
    if batch_size is not None and not (isinstance(batch_size, int) and batch_size >= 1):
        raise ValueError(f"batch size must be a whole number >= 1, not {batch_size!r}")
    info = {"cluster_start_s": 0.0, "run_s": 0.0, "workers": 1}
    bar = None
    try:
        if serial:
            bar = _bar(len(tasks), progress)
            t = time.perf_counter()
            try:
                for task in tasks:
                    on_result(execute_run(task))
                    bar and bar.update(1)
            finally:
                close_worker_cache()
            info["run_s"] = time.perf_counter() - t
            return info
        from dask.distributed import Client, as_completed

        t = time.perf_counter()
        own_cluster = cluster = None
        if client is None:
            if scheduler:
                client = _connect(scheduler, connect_timeout)
            else:
                n = max_workers or os.cpu_count() or 1
                try:
                    own_cluster = cluster = local_cluster(n)
                except Exception as exc:  # noqa: BLE001 - spawn/port failures of all kinds
                    raise ClusterError(f"cannot start a LocalCluster of {n} workers: "
                                       f"{type(exc).__name__}: {exc}") from None
                client = Client(cluster)
        own_client = own_cluster is not None or scheduler is not None
        try:
            remote = scheduler is not None
            if remote and tasks and not client.scheduler_info().get("workers"):
                try:    # a scheduler without workers would hold the tasks forever
                    client.wait_for_workers(1, timeout=connect_timeout)
                except (TimeoutError, OSError):
                    raise ClusterError(f"the Dask scheduler at {scheduler} has no workers "
                                       f"(waited {connect_timeout:g} s); start some with "
                                       f"'dask worker {scheduler} --nthreads 1'") from None
            info["workers"] = len(client.scheduler_info().get("workers", {}))
            if tasks:   # best effort: an import error shows up in every run's row anyway
                try:
                    client.run(warm_up, tasks[0]["application"])
                except Exception:  # noqa: BLE001
                    pass
            info["cluster_start_s"] = time.perf_counter() - t
            bar = _bar(len(tasks), progress)     # after the cluster is there
            t = time.perf_counter()
            data = None
            if remote and tasks:   # workers may not see our files: ship the SSP once
                with open(tasks[0]["system"], "rb") as fh:
                    data = client.scatter(fh.read(), broadcast=True)
            if crash_dir is not None and not remote:
                tasks = [{**tk, "breadcrumbs": os.path.join(crash_dir, tk["key"])}
                         for tk in tasks]
            size = batch_size or auto_batch_size(len(tasks), info["workers"])
            info["batch_size"] = size
            pending = iter(_chunks(tasks, size))
            limit = max_workers if (remote and max_workers) else len(tasks)
            by_future, tries, live = {}, {}, {}

            def submit(batch):
                ident = batch[0]["key"] + (f"+{len(batch) - 1}" if len(batch) > 1 else "")
                n = tries[ident] = tries.get(ident, 0) + 1
                key = f"runs-{ident}" + (f"-{n}" if n > 1 else "")
                fut = client.submit(execute_batch, batch, data, pure=False, key=key)
                by_future[fut.key] = (batch, ident)
                live[fut.key] = fut
                return fut

            done = 0
            watch = WorkerWatch(client, lambda: list(live.values()), cluster=own_cluster,
                                n_workers=info["workers"])
            with watch:
                ac = as_completed([submit(b) for b in itertools.islice(pending, limit)])
                for fut in ac:
                    batch, ident = by_future.pop(fut.key)
                    live.pop(fut.key, None)
                    try:
                        rows = fut.result()
                    except Exception as exc:  # noqa: BLE001 - KilledWorker and friends
                        if watch.lost:   # cancelled: only the runs a worker died in have rows
                            rows, again = _crashed_rows(batch, exc)[0], []
                        else:
                            rows, again = _after_failure(batch, exc, tries[ident])
                        for b in again:
                            ac.add(submit(b))
                    for row in rows:
                        on_result(row)
                        bar and bar.update(1)
                    done += len(rows)
                    nxt = None if watch.lost else next(pending, None)
                    if nxt is not None:
                        ac.add(submit(nxt))
            info["worker_restarts"] = watch.restarted
            if watch.lost:
                raise ClusterError(f"{watch.lost}; {len(tasks) - done} of {len(tasks)} runs "
                                   "were not run: the same command resumes them")
            info["run_s"] = time.perf_counter() - t
        finally:
            try:   # the workers' extracted folders; best effort (a worker may be gone)
                client.run(close_worker_cache)
            except Exception:  # noqa: BLE001
                pass
            if crash_dir is not None:
                try:    # every record was removed by its run or read by crash_cause
                    os.rmdir(crash_dir)
                except OSError:
                    pass
            if own_client:
                client.close()
            if own_cluster is not None:
                own_cluster.close()
        return info
    finally:
        if bar:
            bar.close()


#: most runs in one Dask task: enough to pay the scheduling round trip once for many short
#: runs, few enough that the journal, the progress bar and the load balance stay fine-grained
MAX_BATCH = 16


def auto_batch_size(n_runs: int, workers: int) -> int:
    """Runs per Dask task: about eight tasks per worker, at most :data:`MAX_BATCH` runs."""
    return max(1, min(MAX_BATCH, math.ceil(n_runs / (8 * max(1, workers)))))


def _chunks(tasks, size):
    for i in range(0, len(tasks), size):
        yield tasks[i:i + size]


def crashed_row(task, error) -> dict:
    return {"run": task["index"], "key": task["key"], **task["run"]["params"],
            "status": STATUS_CRASHED, "error": error, "notes": "", "worker": "",
            "wall_time_s": math.nan, **{k: math.nan for k in task["kpis"]}}


def _after_failure(batch, exc, tries):
    """``(rows, batches to submit again)`` for a batch whose task failed (its worker died).

    The runs' crash records name the run that was in the worker when it died: that run gets
    a ``crashed`` row with the cause and is not run again; the other runs of the batch
    (finished ones, whose rows died with the worker, and those not started) are submitted
    again as one batch. Without a record: a batch that was only queued on the dead worker
    (our LocalCluster, KilledWorker) is submitted again up to :data:`REQUEUE` times; a batch of
    several runs otherwise is split into single runs, so that the one at fault is found; a
    single run gets a ``crashed`` row with Dask's error."""
    rows, rest = _crashed_rows(batch, exc)
    if rows:
        return rows, ([rest] if rest else [])
    if (batch[0].get("breadcrumbs") and type(exc).__name__ == "KilledWorker"
            and tries <= REQUEUE):
        return [], [batch]
    if len(batch) > 1:
        return [], [[t] for t in batch]
    return [crashed_row(batch[0], f"{type(exc).__name__}: {exc}")], []


def _crashed_rows(batch, exc):
    """``(rows, rest)``: a ``crashed`` row for each run of ``batch`` whose crash record names
    the cause of its worker's death, and the runs without one."""
    causes = {t["key"]: crash_cause(t.get("breadcrumbs")) for t in batch}
    rows = [crashed_row(t, f"{causes[t['key']]} [{type(exc).__name__}]") for t in batch
            if causes[t["key"]]]
    return rows, [t for t in batch if not causes[t["key"]]]


def _bar(total, progress):
    if not progress or total == 0:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover
        return None
    return tqdm(total=total, unit="run", desc="sweep", dynamic_ncols=True)
