"""What a failed co-simulation reports: :class:`CoSimulationError` and the files written.

Any FMI status other than OK/warning, an exception, a ``doStep`` call exceeding
``step_timeout`` of wall time or Ctrl-C stops a run. Everything recorded so far is written
to ``out_dir`` (results.csv, results.npz, error.json) when given, and
:class:`CoSimulationError` names the instance, the FMI call, its status, the simulation
time and the last error messages of the FMU's log.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ..runtime.errors import CraneError
from .results import Results
from .slave import FMI_STATUS, CallFailed


class CoSimulationError(CraneError):
    """A co-simulation stopped before its stop time.

    Attributes:
        instance: Instance whose call failed ("" for a master-side failure).
        call: The FMI call (``"fmi2DoStep"``, ...), ``"timeout"`` or ``"interrupted"``.
        time: Simulation time in s at which it happened.
        log: The failing FMU's log messages.
        partial: Results recorded up to the failure.
        interrupted: True when stopped by Ctrl-C.
    """

    def __init__(self, message: str, *, instance: str, call: str, time: float,
                 log: list[str], partial: Results | None, interrupted: bool = False) -> None:
        super().__init__(message)
        self.message = message
        self.instance = instance
        self.call = call
        self.time = time
        self.log = log
        self.partial = partial
        self.interrupted = interrupted

    def report(self) -> dict[str, Any]:
        """JSON-able description (what ``error.json`` holds)."""
        return {"message": self.message, "instance": self.instance, "call": self.call,
                "time": self.time, "log": self.log, "interrupted": self.interrupted}


def write_outputs(results: Results, out_dir: Path, error: CoSimulationError | None = None
                  ) -> None:
    """Write results.csv, results.npz and (on failure) error.json into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    results.to_csv(out_dir / "results.csv")
    results.save(out_dir / "results.npz")
    err = out_dir / "error.json"
    if error is not None:
        err.write_text(json.dumps(error.report(), indent=2) + "\n")
    elif err.exists():
        err.unlink()


def make_failure(exc: CallFailed, t: float, initialising: bool,
                 partial: Results) -> CoSimulationError:
    """The error a run raises for ``exc`` at simulation time ``t`` (s).

    Args:
        exc: What stopped the run.
        t: Simulation time of the failing step (its start) in s.
        initialising: True when it happened before the first step.
        partial: What was recorded; its ``meta["error"]`` receives the report.
    """
    inst = exc.inst
    when = f"t = {t:.6g} s" + (" (initialisation)" if initialising else "")
    interrupted = exc.call == "interrupted"
    if inst is not None:
        status = (f" with status {FMI_STATUS[exc.status]}"
                  if exc.status is not None and 0 <= exc.status < len(FMI_STATUS) else "")
        what = f"{inst.name} ({inst.md.modelName}): {exc.call}{status} at {when}"
        if exc.detail:
            what += f": {exc.detail}"
        log = list(inst.log)
        errors = [m for m in log if not m.startswith(("[ok]", "[warning]"))]
        if errors:
            what += "\n  FMU log: " + "\n  FMU log: ".join(errors[-5:])
    else:
        what = f"{exc.detail} at {when}"
        log = []
    err = CoSimulationError(what, instance=inst.name if inst else "", call=exc.call,
                            time=t, log=log, partial=partial, interrupted=interrupted)
    partial.meta["error"] = err.report()
    return err
