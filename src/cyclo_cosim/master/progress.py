"""Progress of the stepping loop: a tqdm bar on a terminal, or machine-readable lines for CI.

``simulate(..., progress=MODE)``:

* False / None / "none": nothing;
* True / "auto": a tqdm bar on stderr, only when stderr is a terminal and the run is long
  (still running after 0.5 s and expected to take more than 2 s);
* "bar": a tqdm bar from the start, terminal or not, left on screen at the end;
* "lines": one line on stderr at every 10 % of the steps, for logs that are not terminals::

      cyclo-cosim progress: percent=30 step=3000 steps=10000 t=3 elapsed_s=0.52

  ``t`` is the simulated time reached (s), ``elapsed_s`` the wall time of the loop so far.
"""
from __future__ import annotations

import sys
import time

MODES = ("auto", "bar", "lines", "none")


class _Bar:
    def __init__(self, nsteps, lazy):
        self.nsteps, self.lazy = nsteps, lazy
        self.bar = None
        self.t0 = time.perf_counter()
        self.max_chunk = max(1, nsteps // 100)
        if not lazy:
            self._open(0)

    def _open(self, k):
        from tqdm import tqdm
        self.bar = tqdm(total=self.nsteps, initial=k, unit="step", leave=not self.lazy,
                        file=sys.stderr, disable=False, dynamic_ncols=True)

    def update(self, k, t):
        if self.bar is None:
            elapsed = time.perf_counter() - self.t0
            if elapsed > 0.5 and elapsed / max(k, 1) * self.nsteps > 2.0:
                self._open(k)
            return
        self.bar.update(k - self.bar.n)

    def close(self):
        if self.bar is not None:
            self.bar.close()


class _Lines:
    def __init__(self, nsteps):
        self.nsteps = nsteps
        self.t0 = time.perf_counter()
        self.next = 10
        self.max_chunk = max(1, nsteps // 10)

    def update(self, k, t):
        percent = 100 * k // self.nsteps
        if percent < self.next:
            return
        self.next = (percent // 10 + 1) * 10
        print(f"cyclo-cosim progress: percent={percent} step={k} steps={self.nsteps} t={t:g} "
              f"elapsed_s={time.perf_counter() - self.t0:.2f}", file=sys.stderr, flush=True)

    def close(self):
        pass


def reporter(mode, nsteps):
    """The reporter for ``mode`` (see the module docstring), or None."""
    if mode in (False, None, "none") or nsteps <= 0:
        return None
    if mode is True or mode == "auto":
        return _Bar(nsteps, lazy=True) if sys.stderr.isatty() else None
    if mode == "bar":
        return _Bar(nsteps, lazy=False)
    if mode == "lines":
        return _Lines(nsteps)
    from ..errors import MasterError
    raise MasterError(f"progress: unknown mode {mode!r} ({', '.join(MODES)})")
