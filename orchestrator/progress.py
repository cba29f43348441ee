"""Progress reporting of a run: a tqdm bar that appears only in a long run, or the caller's
``progress(fraction)`` callable (:class:`~orchestrator.settings.Output`)."""

import math
import time as _time


def fixed_step_ticks(progress, n_steps):
    """(bar, tick(n), every): ``tick`` called every ``every`` of the ``n_steps`` steps."""
    every = max(1, n_steps // 100)
    if progress is False:
        return None, None, every
    if callable(progress) and progress is not True:
        return None, lambda n: progress(n / n_steps), every
    bar = LateBar(n_steps)
    return bar, bar.tick, every


def fraction_tick(progress):
    """A callable ``progress`` gets the completed fraction (no tqdm bar for a variable-step
    run: it does not know its step count)."""
    return progress if callable(progress) and progress is not True else None


class LateBar:
    """A tqdm bar made only once the run has lasted ``delay`` seconds: a short run never
    imports tqdm (and the multiprocessing lock it creates), and a long one shows the same bar
    as ``tqdm(delay=...)``."""

    def __init__(self, total, delay=1.0):
        self.total, self.bar = total, None
        self.shown_after = _time.perf_counter() + delay

    def tick(self, n):
        if self.bar is None:
            if _time.perf_counter() < self.shown_after:
                return
            try:
                from tqdm import tqdm
            except ImportError:  # pragma: no cover
                self.shown_after = math.inf
                return
            self.bar = tqdm(total=self.total, unit="step", leave=False)
        self.bar.update(n - self.bar.n)

    def close(self):
        if self.bar is not None:
            self.bar.close()
