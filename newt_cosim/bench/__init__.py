"""Benchmarks, one home (method and figures in docs/benchmarks.md):

* ``newt-cosim bench`` (:mod:`.master`): our master against FMPy, libcosim and the bare FMI-call
  floor, each runner of :mod:`.runners` in its own worker process;
* ``python -m newt_cosim.bench.profile_hot_loop``: where the time of one macro step goes;
* ``python -m newt_cosim.bench.sweep``: throughput of a Newt sweep on 1 and 2 Dask workers.
* ``python -m newt_cosim.bench.study``: study runs per second on the native and the PythonFMU SSP
  with the stepping floor beside it, and the whole ``newt-cosim sweep`` command.
"""
