"""Raw FMI 2.0 / 3.0 calls on one FMU binary in a child process, one JSON request per line.

tests/test_fmi_state_machine.py drives this child with random call sequences: a crash
(segfault, heap corruption, abort) ends the child, not pytest, and the parent sees how
far it got. The calls go straight through ctypes to the Linux binary
(``binaries/linux64/<id>.so`` or ``binaries/x86_64-linux/<id>.so``; no fmpy wrapper that
raises or checks first), with NULL pointers, stale instance pointers and arbitrary values
passed as asked. :class:`Driver` holds what both FMI versions share (the protocol, saved
and serialized states and how they are spoilt, the injected fatal error, the clean run);
:class:`Driver2` and :class:`Driver3` the calls of each version; :func:`open_driver` picks
one from the model description.

Request: ``{"op": ..., ...}``; response: ``{"status": int, "value": ..., "log":
[[status, category, message], ...]}`` with every message logged during the call. Ops:
``instantiate`` (logging), ``free``, ``setup`` (FMI 2.0: tol_def, tol, t0, stop_def, stop),
``enter`` (FMI 3.0 takes setup's arguments), ``exit``, ``terminate``, ``reset``,
``dostep`` (t, h), ``get``/``set`` (type: R I B S, FMI 3.0 also L U F for Int64, UInt64,
Float32; vrs, values, null: pass NULL arrays), ``debug`` (on, cats), ``get_state`` (slot),
``set_state``/``free_state`` (slot), ``serialize`` (slot, blob), ``deserialize`` (blob,
slot, how: good/garbage/flip/short/foreign/format), ``fatal`` (a reset whose re-created
model raises: see :meth:`Driver.fatal`), ``clean_run`` (steps, h, inputs: see
:meth:`Driver.clean_run`), ``quit``.
"""

from __future__ import annotations

import ctypes as C
import gc
import json
import random
import struct
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

ALLOC = C.CFUNCTYPE(C.c_void_p, C.c_size_t, C.c_size_t)
FREE = C.CFUNCTYPE(None, C.c_void_p)
d, sz = C.c_double, C.c_size_t

#: The serialized-state header both wrappers write (build/native/guard_common.c StateHeader).
GUID_AT, GUID_LEN, FORMAT_AT, CHECKSUM_AT, HEADER = 16, 64, 8, 120, 128


def fnv1a(data: bytes, h: int = 14695981039346656037) -> int:
    for b in data:
        h = ((h ^ b) * 1099511628211) & 0xFFFFFFFFFFFFFFFF
    return h


def resealed(data: bytearray) -> bytearray:
    """The header's checksum recomputed (a state another FMU or version wrote intact)."""
    data[CHECKSUM_AT:HEADER] = bytes(8)
    data[CHECKSUM_AT:HEADER] = struct.pack("<Q", fnv1a(bytes(data)))
    return data


class Driver:
    """What both FMI versions share; subclasses provide the calls (``fn`` names them)."""

    FN: dict[str, str] = {}
    PLATFORM = ""
    PREFIX = ""
    CTYPE: dict[str, Any] = {}  # type letter -> ctypes type
    TYPE_NAME: dict[str, str] = {}  # type letter -> the name in fmiXGet<name>

    def __init__(self, unzipped: Path, md: ET.Element) -> None:
        self.md = md
        self.model_name = md.get("modelName", "")
        self.outputs = [int(v.get("valueReference")) for v in self.variables()
                        if v.get("causality") == "output"]
        model_id = md.find("CoSimulation").get("modelIdentifier")
        self.lib = C.CDLL(str(unzipped / "binaries" / self.PLATFORM / f"{model_id}.so"))
        self.log: list[list[Any]] = []
        self.comp: int | None = None
        self.slots: dict[int, C.c_void_p] = {}
        self.blobs: dict[int, bytes] = {}
        self.rng = random.Random(7)

    def variables(self) -> list[ET.Element]:
        raise NotImplementedError

    def _log(self, status: int, category: bytes | None, message: bytes | None) -> None:
        self.log.append([int(status), (category or b"").decode(), (message or b"").decode()])

    def call_fn(self, fn: str, *args: Any) -> int:
        return int(getattr(self.lib, fn)(C.c_void_p(self.comp), *args))

    def call(self, op: str, *args: Any) -> int:
        return self.call_fn(self.FN[op], *args)

    def instantiate(self, logging: bool) -> int | None:
        raise NotImplementedError

    def get_set(self, req: dict[str, Any]) -> tuple[int, Any]:
        t, vrs, null = req["type"], req["vrs"], req.get("null")
        n = len(vrs)
        vr_arr = None if null else (C.c_uint * n)(*vrs)
        # FMI 3.0 passes the number of values after the values (arrays: not one per vr).
        n_values = (sz(n),) if self.PREFIX == "fmi3" else ()
        fn = f"{self.PREFIX}{req['op'].capitalize()}{self.TYPE_NAME[t]}"
        if req["op"] == "get":
            vals = (self.CTYPE[t] * n)()
            s = self.call_fn(fn, vr_arr, sz(n), None if null else vals, *n_values)
            return s, values_out(vals) if s == 0 else None
        vals = (self.CTYPE[t] * n)(*(v.encode() if isinstance(v, str) else v
                                     for v in req["values"]))
        return self.call_fn(fn, vr_arr, sz(n), None if null else vals, *n_values), None

    def version_op(self, req: dict[str, Any]) -> tuple[int, Any]:
        raise ValueError(f"unknown op {req['op']!r}")

    def fatal(self) -> int:
        """Reset with the model class's constructor raising: the re-creation fails (as when
        the model cannot be built any more), which leaves the instance fatal. pythonfmu's
        exception path releases references it does not own (the class; pythonfmu3 also the
        previous log queue); they are given here first, so that only the wrapper's handling
        of the fatal instance is under test, not the library's bookkeeping."""
        incref = C.pythonapi.Py_IncRef
        incref.argtypes = [C.py_object]
        gc.collect()
        live = [o for o in gc.get_objects() if type(o).__name__ == self.model_name
                and hasattr(type(o), "C_ENTRY_POINTS")]
        assert live, f"no Python object of {self.model_name} in this process"
        cls = type(live[0])
        for _ in range(2):
            incref(cls)
            for obj in live:
                incref(obj)
                incref(obj._get_log_queue())
        init = cls.__init__

        def refuse(self: Any, **_: Any) -> None:
            raise RuntimeError("injected: the model cannot be re-created")

        cls.__init__ = refuse
        try:
            return self.call("reset")
        finally:
            cls.__init__ = init

    def handle(self, req: dict[str, Any]) -> tuple[int, Any]:
        op = req["op"]
        if op == "instantiate":
            self.comp = self.instantiate(req.get("logging", True))
            return (0 if self.comp else 3), None
        if op == "free":
            self.lib[self.FN["free"]](C.c_void_p(self.comp))
            return 0, None  # self.comp stays: later calls pass the stale pointer
        if op in ("exit", "terminate", "reset"):
            return self.call(op), None
        if op == "fatal":
            return self.fatal(), None
        if op in ("get", "set"):
            return self.get_set(req)
        if op == "debug":
            cats = [c.encode() for c in req["cats"]]
            arr = (C.c_char_p * len(cats))(*cats)
            return self.call("debug", int(req["on"]), sz(len(cats)), arr), None
        if op == "get_state":
            st = C.c_void_p()
            s = self.call("get_state", C.byref(st))
            if s == 0:
                self.slots[req["slot"]] = st
            return s, None
        if op == "set_state":
            return self.call("set_state", self.slots[req["slot"]]), None
        if op == "free_state":
            st = self.slots[req["slot"]]
            s = self.call("free_state", C.byref(st))
            if s == 0:
                del self.slots[req["slot"]]
            return s, None
        if op == "serialize":
            size = sz()
            s = self.call("ser_size", self.slots[req["slot"]], C.byref(size))
            if s != 0:
                return s, None
            buf = C.create_string_buffer(size.value)
            s = self.call("serialize", self.slots[req["slot"]], buf, size)
            if s == 0:
                self.blobs[req["blob"]] = buf.raw
            return s, None
        if op == "deserialize":
            data = self.spoilt(bytearray(self.blobs[req["blob"]]), req["how"])
            st = C.c_void_p()
            s = self.call("deserialize", bytes(data), sz(len(data)), C.byref(st))
            if s == 0:
                self.slots[req["slot"]] = st
            return s, None
        if op == "clean_run":
            return self.clean_run(req["steps"], req["h"], req.get("inputs", {}))
        return self.version_op(req)

    def spoilt(self, data: bytearray, how: str) -> bytearray:
        """A serialized state as ``how`` says: ``good``, ``garbage`` (random bytes),
        ``flip`` (one bit), ``short`` (truncated), ``foreign`` (another FMU's GUID in an
        otherwise intact header), ``format`` (another format version, intact header)."""
        if how == "garbage":
            return bytearray(self.rng.randbytes(self.rng.randrange(0, 4000)))
        if how == "flip":
            data[self.rng.randrange(len(data))] ^= 1 << self.rng.randrange(8)
        elif how == "short":
            data = data[:self.rng.randrange(len(data))]
        elif how == "foreign":
            data[GUID_AT:GUID_AT + GUID_LEN] = b"0f0f0f0f-other-fmu".ljust(GUID_LEN, b"\0")
            data = resealed(data)
        elif how == "format":
            data[FORMAT_AT:FORMAT_AT + 4] = struct.pack("<I", 2)
            data = resealed(data)
        return data

    def clean_run(self, steps: int, h: float,
                  inputs: dict[str, list[float]]) -> tuple[int, Any]:
        """A fresh instance from start values; before step k every input ``vr`` is set to
        ``inputs[vr][k]``; the outputs after every step as float.hex."""
        saved, self.comp = self.comp, self.instantiate(True)
        try:
            if not self.comp:
                return 3, None
            status = self.start_clean()
            n = len(self.outputs)
            vrs, vals = (C.c_uint * n)(*self.outputs), (C.c_double * n)()
            in_vrs = (C.c_uint * len(inputs))(*map(int, inputs))
            rows = []
            for k in range(steps):
                if inputs:
                    now = (C.c_double * len(inputs))(*(v[k] for v in inputs.values()))
                    status = max(status, self.set_reals(in_vrs, len(inputs), now))
                status = max(status, self.step(k * h, h))
                status = max(status, self.get_reals(vrs, n, vals))
                rows.append([float(v).hex() for v in vals])
            status = max(status, self.call("terminate"))
            self.lib[self.FN["free"]](C.c_void_p(self.comp))
            return status, rows
        finally:
            self.comp = saved

    def start_clean(self) -> int:
        raise NotImplementedError

    def step(self, t: float, h: float) -> int:
        raise NotImplementedError

    def set_reals(self, vrs: Any, n: int, vals: Any) -> int:
        return self.call("setR", vrs, sz(n), vals)

    def get_reals(self, vrs: Any, n: int, vals: Any) -> int:
        return self.call("getR", vrs, sz(n), vals)


# -- FMI 2.0 ---------------------------------------------------------------------------

LOGGER2 = C.CFUNCTYPE(None, C.c_void_p, C.c_char_p, C.c_int, C.c_char_p, C.c_char_p)


class Callbacks2(C.Structure):
    _fields_ = [("logger", LOGGER2), ("allocateMemory", ALLOC), ("freeMemory", FREE),
                ("stepFinished", C.c_void_p), ("componentEnvironment", C.c_void_p)]


CTYPE2 = {"R": C.c_double, "I": C.c_int, "B": C.c_int, "S": C.c_char_p}
NAME2 = {"R": "Real", "I": "Integer", "B": "Boolean", "S": "String"}


class Driver2(Driver):
    FN = {"free": "fmi2FreeInstance", "exit": "fmi2ExitInitializationMode",
          "terminate": "fmi2Terminate", "reset": "fmi2Reset", "debug": "fmi2SetDebugLogging",
          "get_state": "fmi2GetFMUstate", "set_state": "fmi2SetFMUstate",
          "free_state": "fmi2FreeFMUstate", "ser_size": "fmi2SerializedFMUstateSize",
          "serialize": "fmi2SerializeFMUstate", "deserialize": "fmi2DeSerializeFMUstate",
          "getR": "fmi2GetReal", "setR": "fmi2SetReal"}
    PLATFORM = "linux64"
    PREFIX = "fmi2"
    CTYPE = CTYPE2
    TYPE_NAME = NAME2

    def __init__(self, unzipped: Path, md: ET.Element) -> None:
        super().__init__(unzipped, md)
        self.guid = md.get("guid", "").encode()
        self.resources = (unzipped / "resources").as_uri().encode()
        self.lib.fmi2Instantiate.restype = C.c_void_p
        self.lib.fmi2Instantiate.argtypes = [C.c_char_p, C.c_int, C.c_char_p, C.c_char_p,
                                             C.c_void_p, C.c_int, C.c_int]
        self.lib.fmi2FreeInstance.argtypes = [C.c_void_p]
        self.lib.fmi2FreeInstance.restype = None
        libc = C.CDLL(None)
        self.cb = Callbacks2(LOGGER2(lambda env, name, s, c, m: self._log(s, c, m)),
                             ALLOC(C.cast(libc.calloc, C.c_void_p).value),
                             FREE(C.cast(libc.free, C.c_void_p).value), None, None)

    def variables(self) -> list[ET.Element]:
        return list(self.md.iter("ScalarVariable"))

    def instantiate(self, logging: bool) -> int | None:
        return self.lib.fmi2Instantiate(b"a", 1, self.guid, self.resources, C.byref(self.cb),
                                        0, int(logging))

    def version_op(self, req: dict[str, Any]) -> tuple[int, Any]:
        if req["op"] == "setup":
            return self.call_fn("fmi2SetupExperiment", int(req["tol_def"]), d(req["tol"]),
                                d(req["t0"]), int(req["stop_def"]), d(req["stop"])), None
        if req["op"] == "enter":
            return self.call_fn("fmi2EnterInitializationMode"), None
        if req["op"] == "dostep":
            return self.step(req["t"], req["h"]), None
        return super().version_op(req)

    def start_clean(self) -> int:
        return max(self.call_fn("fmi2SetupExperiment", 0, d(0), d(0), 0, d(0)),
                   self.call_fn("fmi2EnterInitializationMode"), self.call("exit"))

    def step(self, t: float, h: float) -> int:
        return self.call_fn("fmi2DoStep", d(t), d(h), 1)


# -- FMI 3.0 ---------------------------------------------------------------------------

LOGGER3 = C.CFUNCTYPE(None, C.c_void_p, C.c_int, C.c_char_p, C.c_char_p)
CTYPE3 = {"R": C.c_double, "I": C.c_int32, "L": C.c_int64, "U": C.c_uint64, "B": C.c_bool,
          "S": C.c_char_p, "F": C.c_float}
NAME3 = {"R": "Float64", "I": "Int32", "L": "Int64", "U": "UInt64", "B": "Boolean",
         "S": "String", "F": "Float32"}


class Driver3(Driver):
    FN = {"free": "fmi3FreeInstance", "exit": "fmi3ExitInitializationMode",
          "terminate": "fmi3Terminate", "reset": "fmi3Reset", "debug": "fmi3SetDebugLogging",
          "get_state": "fmi3GetFMUState", "set_state": "fmi3SetFMUState",
          "free_state": "fmi3FreeFMUState", "ser_size": "fmi3SerializedFMUStateSize",
          "serialize": "fmi3SerializeFMUState", "deserialize": "fmi3DeserializeFMUState",
          "getR": "fmi3GetFloat64", "setR": "fmi3SetFloat64"}
    PLATFORM = "x86_64-linux"
    PREFIX = "fmi3"
    CTYPE = CTYPE3
    TYPE_NAME = NAME3

    def __init__(self, unzipped: Path, md: ET.Element) -> None:
        super().__init__(unzipped, md)
        self.token = md.get("instantiationToken", "").encode()
        self.resources = f"{unzipped / 'resources'}/".encode()
        f = self.lib.fmi3InstantiateCoSimulation
        f.restype = C.c_void_p
        f.argtypes = [C.c_char_p, C.c_char_p, C.c_char_p, C.c_bool, C.c_bool, C.c_bool,
                      C.c_bool, C.c_void_p, sz, C.c_void_p, LOGGER3, C.c_void_p]
        self.lib.fmi3FreeInstance.argtypes = [C.c_void_p]
        self.lib.fmi3FreeInstance.restype = None
        self.logger = LOGGER3(lambda env, s, c, m: self._log(s, c, m))

    def variables(self) -> list[ET.Element]:
        return [v for v in self.md.find("ModelVariables")]

    def instantiate(self, logging: bool) -> int | None:
        return self.lib.fmi3InstantiateCoSimulation(
            b"a", self.token, self.resources, False, bool(logging), False, False, None, 0,
            None, self.logger, None)

    def version_op(self, req: dict[str, Any]) -> tuple[int, Any]:
        if req["op"] == "enter":
            return self.enter(req["tol_def"], req["tol"], req["t0"], req["stop_def"],
                              req["stop"]), None
        if req["op"] == "dostep":
            return self.step(req["t"], req["h"]), None
        return super().version_op(req)

    def enter(self, tol_def: bool, tol: float, t0: float, stop_def: bool, stop: float) -> int:
        return self.call_fn("fmi3EnterInitializationMode", C.c_bool(tol_def), d(tol), d(t0),
                            C.c_bool(stop_def), d(stop))

    def set_reals(self, vrs: Any, n: int, vals: Any) -> int:
        return self.call("setR", vrs, sz(n), vals, sz(n))

    def get_reals(self, vrs: Any, n: int, vals: Any) -> int:
        return self.call("getR", vrs, sz(n), vals, sz(n))

    def start_clean(self) -> int:
        return max(self.enter(False, 0.0, 0.0, False, 0.0), self.call("exit"))

    def step(self, t: float, h: float) -> int:
        flags = [C.c_bool(True) for _ in range(3)]
        last = d()
        return self.call_fn("fmi3DoStep", d(t), d(h), C.c_bool(True),
                            *(C.byref(f) for f in flags), C.byref(last))


def values_out(vals: Any) -> list[Any]:
    """JSON-able values: strings decoded, floats as float.hex (bit-exact)."""
    return [v.decode() if isinstance(v, bytes) else (v.hex() if isinstance(v, float) else v)
            for v in vals]


def open_driver(unzipped: Path) -> Driver:
    md = ET.parse(unzipped / "modelDescription.xml").getroot()
    cls = Driver3 if md.get("fmiVersion", "").startswith("3") else Driver2
    return cls(unzipped, md)


def main() -> None:
    drv = open_driver(Path(sys.argv[1]))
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
