"""Run a script of FMI calls on cranefmu FMUs in a child process and report each call.

The robustness tests drive FMUs into error states on purpose. A crash there (a segfault in
pythonfmu's C layer, a heap corruption) must show up as a failed test, not kill pytest, so
the calls run in a child (``python tests/robust_script.py`` reading the script as JSON on
stdin). The child prints one JSON line per call as soon as it returns, so the parent knows
exactly how far it got even if the child dies; the parent judges the run by these reports,
and separately by the exit code.

A script is a list of operations on named instances (``conftest.FmuInstance``):

==========================================  ===========================================
``{"op": "new", "inst": "a", "fmu": "Drive"}``  instantiate (logging on)
``{"op": "set", "inst": "a", "values": {..}}``  setReal/setString by name
``{"op": "init", "inst": "a", "params": {..}}`` set, setupExperiment(0), enter/exit init
``{"op": "setup"|"enter"|"exit"|"terminate"|"reset"|"free", "inst": "a"}``
``{"op": "step", "inst": "a", "h": 0.01}``      doStep(t, h) at the instance's time
                                                (advanced only when the step succeeds)
``{"op": "dostep", "inst": "a", "t": 0, "h": 0}`` raw doStep
``{"op": "get", "inst": "a", "names": [..]}``   getReal by name
``{"op": "get_vr"|"set_vr", "inst": "a", "vrs": [..], "values": [..]}``  raw references
``{"op": "get_string", "inst": "a", "vrs": [..]}``
``{"op": "refcounts", "inst": "a"}``            value: reference counts of the FMU's
                                                Python slave object, its log queue and
                                                its class (the FMU runs in this process)
==========================================  ===========================================

Each report: ``{"i", "op", "status": FMI status (0 ok ... 4 fatal) or -1 for a Python
exception in the child, "value", "log": [[status, message], ...] logged during the call}``.
Floats travel as JSON with NaN/Infinity (Python's json accepts them).
"""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
PYTHON = sys.executable


@dataclass
class Outcome:
    """What the child reported: one entry per completed call, its exit code and stderr."""

    reports: list[dict[str, Any]]
    returncode: int
    stderr: str
    finished: bool

    def status(self, i: int) -> int:
        return self.reports[i]["status"]

    def errors(self, i: int) -> str:
        """Messages logged with status >= error during call ``i``, one per line."""
        return "\n".join(m for s, m in self.reports[i]["log"] if s >= 3)

    def describe(self) -> str:
        """Text for assertion messages: how far the child got and how it ended."""
        last = self.reports[-1] if self.reports else None
        return (f"child rc={self.returncode}, {len(self.reports)} calls reported, "
                f"finished={self.finished}, last={last}, stderr tail: {self.stderr[-1500:]}")


def run_script(unzipped: dict[str, Path], script: list[dict[str, Any]],
               timeout: float = 120.0) -> Outcome:
    """Run ``script`` in a child process; ``unzipped`` maps model names to extracted FMUs."""
    payload = json.dumps({"fmus": {k: str(v) for k, v in unzipped.items()},
                          "script": script})
    try:
        proc = subprocess.run([PYTHON, str(Path(__file__).resolve())], input=payload,
                              capture_output=True, text=True, timeout=timeout, cwd=HERE)
        out, err, rc = proc.stdout, proc.stderr, proc.returncode
    except subprocess.TimeoutExpired as exc:
        out = exc.stdout.decode() if isinstance(exc.stdout, bytes) else (exc.stdout or "")
        err = "TIMEOUT\n" + (exc.stderr.decode() if isinstance(exc.stderr, bytes)
                             else (exc.stderr or ""))
        rc = -9
    reports = []
    finished = False
    for line in out.splitlines():
        if line.startswith("{\"i\""):
            reports.append(json.loads(line))
        elif line.strip() == "DONE":
            finished = True
    return Outcome(reports, rc, err, finished)


# -- child side ------------------------------------------------------------------------------


def _refcounts(instance_name: str) -> list[int]:
    """sys.getrefcount of the slave object named ``instance_name``, of its log queue and
    of its class (minus the references this function holds)."""
    import gc

    slaves = [o for o in gc.get_objects()
              if hasattr(o, "_get_log_queue") and getattr(o, "instance_name", None)
              == instance_name]
    if len(slaves) != 1:
        raise RuntimeError(f"{len(slaves)} slave objects named {instance_name!r}")
    slave = slaves[0]
    queue = slave._get_log_queue()
    del slaves
    # getrefcount's argument and the local names add one reference each.
    return [sys.getrefcount(slave) - 2, sys.getrefcount(queue) - 2,
            sys.getrefcount(type(slave)) - 1]


def _child() -> None:
    from fmpy.fmi1 import FMICallException

    from conftest import FmuInstance

    req = json.loads(sys.stdin.read())
    fmus = {k: Path(v) for k, v in req["fmus"].items()}
    insts: dict[str, Any] = {}
    for i, op in enumerate(req["script"]):
        kind = op["op"]
        name = op.get("inst", "a")
        inst = insts.get(name)
        mark = len(inst.log) if inst is not None else 0
        status, value = 0, None
        try:
            if kind == "new":
                inst = insts[name] = FmuInstance(op["fmu"], fmus[op["fmu"]], name)
                mark = 0
            elif kind == "set":
                inst.set(op["values"])
            elif kind == "init":
                inst.initialize(op.get("params") or {}, op.get("start", 0.0))
            elif kind == "setup":
                inst.slave.setupExperiment(startTime=op.get("start", 0.0))
            elif kind == "enter":
                inst.slave.enterInitializationMode()
            elif kind == "exit":
                inst.slave.exitInitializationMode()
            elif kind == "step":
                inst.step(op["h"])
            elif kind == "dostep":
                inst.slave.doStep(currentCommunicationPoint=op["t"],
                                  communicationStepSize=op["h"])
            elif kind == "get":
                value = inst.get(op["names"])
            elif kind == "get_vr":
                value = list(inst.slave.getReal(op["vrs"]))
            elif kind == "set_vr":
                inst.slave.setReal(op["vrs"], op["values"])
            elif kind == "get_string":
                value = [s.decode() if isinstance(s, bytes) else s
                         for s in inst.slave.getString(op["vrs"])]
            elif kind == "refcounts":
                value = _refcounts(name)
            elif kind == "terminate":
                inst.slave.terminate()
            elif kind == "reset":
                inst.slave.reset()
                inst.time = 0.0
            elif kind == "free":
                inst.free()
            else:
                raise ValueError(f"unknown op {kind!r}")
        except FMICallException as exc:
            status = int(exc.status)
        except Exception as exc:  # reported, not fatal for the child
            status, value = -1, f"{type(exc).__name__}: {exc}"
        log = [[s, m] for s, _c, m in inst.log[mark:]] if inst is not None else []
        print(json.dumps({"i": i, "op": kind, "status": status, "value": value, "log": log}),
              flush=True)
    print("DONE", flush=True)


if __name__ == "__main__":
    _child()
