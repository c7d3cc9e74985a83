"""Observers of a co-simulation run (the hook of :func:`cranefmu.cosim.master.simulate_system`).

An observer sees a run start, progress and finish; it never changes the run. The run calls
:meth:`Observer.steps_done` about 200 times in total (every ``max(1, n_steps // 200)``
steps), never per communication step, so observers add nothing to the stepping loop's
per-step cost. :class:`ProgressBar` (``cranefmu run``'s bar) is one; ``cranefmu bench``
times FMI calls through the other hook, the slave factory (:mod:`cranefmu.cosim.slave`).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping
from typing import Any


def interactive() -> bool:
    """True when stderr is a terminal and ``CI`` is unset: only then are progress bars shown."""
    return sys.stderr.isatty() and not os.environ.get("CI")


class Observer:
    """Hooks of one run; the defaults do nothing, subclasses override what they need."""

    def run_started(self, n_steps: int, meta: Mapping[str, Any]) -> None:
        """After initialisation, before the first step.

        Args:
            n_steps: Communication steps the run will take.
            meta: The run's settings (what ``Results.meta`` will hold).
        """

    def steps_done(self, steps: int, t: float) -> None:
        """``steps`` communication steps are done; the FMUs are at time ``t`` (s)."""

    def run_finished(self, status: str) -> None:
        """The run ended: ``"ok"``, ``"failed"`` or ``"interrupted"`` (also after a failure
        in initialisation, when :meth:`run_started` was never called)."""


class ProgressBar(Observer):
    """A tqdm bar on stderr, in communication steps."""

    def __init__(self) -> None:
        self._bar: Any = None
        self._shown = 0

    def run_started(self, n_steps: int, meta: Mapping[str, Any]) -> None:
        from tqdm import tqdm

        self._bar = tqdm(total=n_steps, unit="step", unit_scale=True, file=sys.stderr,
                         leave=False)

    def steps_done(self, steps: int, t: float) -> None:
        if self._bar is not None:
            self._bar.update(steps - self._shown)
            self._shown = steps

    def run_finished(self, status: str) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
