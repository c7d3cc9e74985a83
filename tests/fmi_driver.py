"""Raw FMI 2.0 calls on one FMU binary in a child process, one JSON request per line.

tests/test_fmi_state_machine.py drives this child with random call sequences: a crash
(segfault, heap corruption, abort) ends the child, not pytest, and the parent sees how
far it got. The calls go straight through ctypes to ``binaries/linux64/<id>.so`` (no
fmpy wrapper that raises or checks first), with NULL pointers, stale instance pointers and
arbitrary values passed as asked.

Request: ``{"op": ..., ...}``; response: ``{"status": int, "value": ..., "log":
[[status, category, message], ...]}`` with every message logged during the call. Ops:
``instantiate`` (logging), ``free``, ``setup`` (tol_def, tol, t0, stop_def, stop),
``enter``, ``exit``, ``terminate``, ``reset``, ``dostep`` (t, h), ``get``/``set`` (type
R/I/B/S, vrs, values, null: pass NULL arrays), ``debug`` (on, cats), ``get_state`` (slot),
``set_state``/``free_state`` (slot), ``serialize`` (slot, blob), ``deserialize`` (blob,
slot, how: good/garbage/flip/short), ``clean_run`` (steps, h, inputs: see
:meth:`Driver.clean_run`), ``quit``.
"""

from __future__ import annotations

import ctypes as C
import json
import random
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

LOGGER = C.CFUNCTYPE(None, C.c_void_p, C.c_char_p, C.c_int, C.c_char_p, C.c_char_p)
ALLOC = C.CFUNCTYPE(C.c_void_p, C.c_size_t, C.c_size_t)
FREE = C.CFUNCTYPE(None, C.c_void_p)


class Callbacks(C.Structure):
    _fields_ = [("logger", LOGGER), ("allocateMemory", ALLOC), ("freeMemory", FREE),
                ("stepFinished", C.c_void_p), ("componentEnvironment", C.c_void_p)]


CTYPE = {"R": C.c_double, "I": C.c_int, "B": C.c_int, "S": C.c_char_p}
NAME = {"R": "Real", "I": "Integer", "B": "Boolean", "S": "String"}


class Driver:
    def __init__(self, unzipped: Path) -> None:
        md = ET.parse(unzipped / "modelDescription.xml").getroot()
        self.guid = md.get("guid", "").encode()
        model_id = md.find("CoSimulation").get("modelIdentifier")
        self.resources = (unzipped / "resources").as_uri().encode()
        self.outputs = [int(v.get("valueReference")) for v in md.iter("ScalarVariable")
                        if v.get("causality") == "output"]
        self.lib = C.CDLL(str(unzipped / "binaries" / "linux64" / f"{model_id}.so"))
        self.lib.fmi2Instantiate.restype = C.c_void_p
        self.lib.fmi2Instantiate.argtypes = [C.c_char_p, C.c_int, C.c_char_p, C.c_char_p,
                                             C.c_void_p, C.c_int, C.c_int]
        self.lib.fmi2FreeInstance.argtypes = [C.c_void_p]
        self.lib.fmi2FreeInstance.restype = None
        self.log: list[list[Any]] = []
        libc = C.CDLL(None)
        self.cb = Callbacks(LOGGER(self._log), ALLOC(C.cast(libc.calloc, C.c_void_p).value),
                            FREE(C.cast(libc.free, C.c_void_p).value), None, None)
        self.comp: int | None = None
        self.slots: dict[int, C.c_void_p] = {}
        self.blobs: dict[int, bytes] = {}
        self.rng = random.Random(7)

    def _log(self, env, name, status, category, message) -> None:  # noqa: ANN001
        self.log.append([int(status), (category or b"").decode(), (message or b"").decode()])

    def instantiate(self, logging: bool) -> int | None:
        return self.lib.fmi2Instantiate(b"a", 1, self.guid, self.resources, C.byref(self.cb),
                                        0, int(logging))

    def call(self, fn: str, *args: Any) -> int:
        return int(getattr(self.lib, fn)(C.c_void_p(self.comp), *args))

    def handle(self, req: dict[str, Any]) -> tuple[int, Any]:
        op = req["op"]
        d = C.c_double
        if op == "instantiate":
            self.comp = self.instantiate(req.get("logging", True))
            return (0 if self.comp else 3), None
        if op == "free":
            self.lib.fmi2FreeInstance(C.c_void_p(self.comp))
            return 0, None  # self.comp stays: later calls pass the stale pointer
        if op == "setup":
            return self.call("fmi2SetupExperiment", int(req["tol_def"]), d(req["tol"]),
                             d(req["t0"]), int(req["stop_def"]), d(req["stop"])), None
        if op in ("enter", "exit", "terminate", "reset"):
            fn = {"enter": "fmi2EnterInitializationMode", "exit": "fmi2ExitInitializationMode",
                  "terminate": "fmi2Terminate", "reset": "fmi2Reset"}[op]
            return self.call(fn), None
        if op == "dostep":
            return self.call("fmi2DoStep", d(req["t"]), d(req["h"]), 1), None
        if op in ("get", "set"):
            t, vrs = req["type"], req["vrs"]
            n = len(vrs)
            vr_arr = None if req.get("null") else (C.c_uint * n)(*vrs)
            if op == "get":
                vals = (CTYPE[t] * n)()
                s = self.call(f"fmi2Get{NAME[t]}", vr_arr, C.c_size_t(n),
                              None if req.get("null") else vals)
                out = [v.decode() if isinstance(v, bytes) else
                       (v.hex() if isinstance(v, float) else v) for v in vals] if s == 0 else None
                return s, out
            raw = [v.encode() if isinstance(v, str) else v for v in req["values"]]
            vals = (CTYPE[t] * n)(*raw)
            return self.call(f"fmi2Set{NAME[t]}", vr_arr, C.c_size_t(n),
                             None if req.get("null") else vals), None
        if op == "debug":
            cats = [c.encode() for c in req["cats"]]
            arr = (C.c_char_p * len(cats))(*cats)
            return self.call("fmi2SetDebugLogging", int(req["on"]), C.c_size_t(len(cats)),
                             arr), None
        if op == "get_state":
            st = C.c_void_p()
            s = self.call("fmi2GetFMUstate", C.byref(st))
            if s == 0:
                self.slots[req["slot"]] = st
            return s, None
        if op == "set_state":
            return self.call("fmi2SetFMUstate", self.slots[req["slot"]]), None
        if op == "free_state":
            st = self.slots.pop(req["slot"])
            return self.call("fmi2FreeFMUstate", C.byref(st)), None
        if op == "serialize":
            size = C.c_size_t()
            s = self.call("fmi2SerializedFMUstateSize", self.slots[req["slot"]], C.byref(size))
            if s != 0:
                return s, None
            buf = C.create_string_buffer(size.value)
            s = self.call("fmi2SerializeFMUstate", self.slots[req["slot"]], buf, size)
            if s == 0:
                self.blobs[req["blob"]] = buf.raw
            return s, None
        if op == "deserialize":
            data = bytearray(self.blobs[req["blob"]])
            how = req["how"]
            if how == "garbage":
                data = bytearray(self.rng.randbytes(self.rng.randrange(0, 4000)))
            elif how == "flip":
                data[self.rng.randrange(len(data))] ^= 1 << self.rng.randrange(8)
            elif how == "short":
                data = data[:self.rng.randrange(len(data))]
            st = C.c_void_p()
            s = self.call("fmi2DeSerializeFMUstate", bytes(data), C.c_size_t(len(data)),
                          C.byref(st))
            if s == 0:
                self.slots[req["slot"]] = st
            return s, None
        if op == "clean_run":
            return self.clean_run(req["steps"], req["h"], req.get("inputs", {}))
        raise ValueError(f"unknown op {op!r}")

    def clean_run(self, steps: int, h: float,
                  inputs: dict[str, list[float]]) -> tuple[int, Any]:
        """A fresh instance from start values; before step k every input ``vr`` is set to
        ``inputs[vr][k]``; the outputs after every step as float.hex."""
        comp = self.instantiate(True)
        if not comp:
            return 3, None
        lib, c = self.lib, C.c_void_p(comp)
        rows = []
        status = max(lib.fmi2SetupExperiment(c, 0, C.c_double(0), C.c_double(0), 0,
                                             C.c_double(0)),
                     lib.fmi2EnterInitializationMode(c), lib.fmi2ExitInitializationMode(c))
        n = len(self.outputs)
        vrs, vals = (C.c_uint * n)(*self.outputs), (C.c_double * n)()
        in_vrs = (C.c_uint * len(inputs))(*map(int, inputs))
        for k in range(steps):
            if inputs:
                now = (C.c_double * len(inputs))(*(v[k] for v in inputs.values()))
                status = max(status, lib.fmi2SetReal(c, in_vrs, C.c_size_t(len(inputs)), now))
            status = max(status, lib.fmi2DoStep(c, C.c_double(k * h), C.c_double(h), 1))
            status = max(status, lib.fmi2GetReal(c, vrs, C.c_size_t(n), vals))
            rows.append([float(v).hex() for v in vals])
        status = max(status, lib.fmi2Terminate(c))
        lib.fmi2FreeInstance(c)
        return status, rows


def main() -> None:
    drv = Driver(Path(sys.argv[1]))
    for line in sys.stdin:
        req = json.loads(line)
        if req["op"] == "quit":
            break
        drv.log = []
        try:
            status, value = drv.handle(req)
        except Exception as exc:  # a driver bug, reported as such
            status, value = -1, f"{type(exc).__name__}: {exc}"
        print(json.dumps({"status": status, "value": value, "log": drv.log}), flush=True)


if __name__ == "__main__":
    main()
