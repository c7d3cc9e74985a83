"""After fmi2Fatal / fmi3Fatal every call but free is refused, and a refused
initialisation logs one message: through the raw FMI functions (tests/fmi_driver.py in a
child process, ctypes straight onto the Linux binary), FMI 2.0 and FMI 3.0.

The fatal state comes from a reset whose model cannot be re-created (the driver's ``fatal``
op makes the model class's constructor raise); afterwards each function is called twice
in a row, with logging on and off, and must return the fatal status with one fatal message
naming it, and the process must go on: a fresh instance then runs bit-identically to one in
a process that never saw the failure.
"""

from __future__ import annotations

import ctypes
import json
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from test_fmi_state_machine import Child, clean_run, reference_run, variables

#: Requests after the fatal reset and the function each one calls (FMI 2.0 name, 3.0 name).
CALLS = [
    ({"op": "setup", "tol_def": False, "tol": 0.0, "t0": 0.0, "stop_def": False, "stop": 0.0},
     "fmi2SetupExperiment", None),
    ({"op": "enter", "tol_def": False, "tol": 0.0, "t0": 0.0, "stop_def": False, "stop": 0.0},
     "fmi2EnterInitializationMode", "fmi3EnterInitializationMode"),
    ({"op": "exit"}, "fmi2ExitInitializationMode", "fmi3ExitInitializationMode"),
    ({"op": "dostep", "t": 0.0, "h": 0.01}, "fmi2DoStep", "fmi3DoStep"),
    ({"op": "get", "type": "R", "vrs": [0]}, "fmi2GetReal", "fmi3GetFloat64"),
    ({"op": "set", "type": "R", "vrs": [0], "values": [1.0]}, "fmi2SetReal", "fmi3SetFloat64"),
    ({"op": "get", "type": "I", "vrs": []}, "fmi2GetInteger", "fmi3GetInt32"),
    ({"op": "get", "type": "F", "vrs": []}, None, "fmi3GetFloat32"),
    ({"op": "set", "type": "S", "vrs": [0], "values": ["x"], "null": True},
     "fmi2SetString", "fmi3SetString"),
    ({"op": "debug", "on": True, "cats": []}, "fmi2SetDebugLogging", "fmi3SetDebugLogging"),
    ({"op": "get_state", "slot": 1}, "fmi2GetFMUstate", "fmi3GetFMUState"),
    ({"op": "set_state", "slot": 0}, "fmi2SetFMUstate", "fmi3SetFMUState"),
    ({"op": "serialize", "slot": 0, "blob": 1}, "fmi2SerializedFMUstateSize",
     "fmi3SerializedFMUStateSize"),
    ({"op": "deserialize", "blob": 0, "slot": 2, "how": "good"}, "fmi2DeSerializeFMUstate",
     "fmi3DeserializeFMUState"),
    ({"op": "terminate"}, "fmi2Terminate", "fmi3Terminate"),
    ({"op": "reset"}, "fmi2Reset", "fmi3Reset"),
    ({"op": "free_state", "slot": 0}, "fmi2FreeFMUstate", "fmi3FreeFMUState"),
]


def unzipped(fmu_extracted: dict[str, Path], fmu3_extracted: dict[str, Path],
             version: int, name: str = "Drive") -> Path:
    return (fmu_extracted if version == 2 else fmu3_extracted)[name]


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("logging", [True, False], ids=["logging", "quiet"])
def test_every_call_after_fatal_is_refused_with_a_message(fmu_extracted, fmu3_extracted,
                                                          version: int, logging: bool) -> None:
    path = unzipped(fmu_extracted, fmu3_extracted, version)
    _vars, h = variables(path)
    child = Child(path)
    try:
        assert child(op="instantiate", logging=logging)["status"] == 0
        assert child(op="get_state", slot=0)["status"] == 0
        assert child(op="serialize", slot=0, blob=0)["status"] == 0
        res = child(op="fatal")
        assert res["status"] == 4, res
        assert len(res["log"]) == 1, res["log"]  # one message: why, and what is left
        status, category, msg = res["log"][0]
        assert (status, category) == (4, "logStatusFatal")
        assert msg.startswith(f"fmi{version}Reset: the model could not be re-created ("
                              "RuntimeError('injected"), msg
        assert f"only fmi{version}FreeInstance remains" in msg
        for req, fn2, fn3 in CALLS:
            fn = fn2 if version == 2 else fn3
            if fn is None:
                continue
            for _ in range(2):
                res = child(**req)
                assert res["status"] == 4, (req, res)
                assert res["log"] == [[4, "logStatusFatal", f"{fn}: not allowed after "
                                       f"fmi{version}Fatal; the instance is unusable, only "
                                       f"fmi{version}FreeInstance may be called"]], (req, res)
        assert child(op="free")["value"] is None
        assert clean_run(child, path, h) == reference_run(path, h)
    finally:
        rc = child.close()
    assert rc == 0


RAW3 = """
import ctypes as C, json, sys
lib = C.CDLL(sys.argv[1])
LOG = C.CFUNCTYPE(None, C.c_void_p, C.c_int, C.c_char_p, C.c_char_p)
log = []
cb = LOG(lambda env, s, c, m: log.append([s, (c or b"").decode(), m.decode()]))
f = lib.fmi3InstantiateCoSimulation
f.restype = C.c_void_p
f.argtypes = [C.c_char_p] * 3 + [C.c_bool] * 4 + [C.c_void_p, C.c_size_t, C.c_void_p, LOG,
                                                  C.c_void_p]
inst = C.c_void_p(f(b"a", sys.argv[2].encode(), sys.argv[3].encode(), False,
                    sys.argv[4] == "1", False, False, None, 0, None, cb, None))
vr, val = (C.c_uint * 1)(int(sys.argv[5])), (C.c_double * 1)(-1.0)
out = [lib.fmi3SetFloat64(inst, vr, C.c_size_t(1), val, C.c_size_t(1))]
out.append(lib.fmi3EnterInitializationMode(inst, False, C.c_double(0), C.c_double(0), False,
                                           C.c_double(0)))
del log[:]
out.append(lib.fmi3ExitInitializationMode(inst))
print(json.dumps({"status": out, "log": log}))
"""


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("logging", [True, False], ids=["logging", "quiet"])
def test_refused_initialisation_logs_exactly_one_message(fmu_extracted, fmu3_extracted,
                                                         version: int, logging: bool) -> None:
    """An out-of-range parameter at exitInitializationMode: our message, and not the
    library's "Fatal py exception ... unknown error" after it."""
    path = unzipped(fmu_extracted, fmu3_extracted, version)
    vr = next(v.vr for v in variables(path)[0] if v.name == "T_drive")
    child = Child(path)
    try:
        assert child(op="instantiate", logging=logging)["status"] == 0
        assert child(op="set", type="R", vrs=[vr], values=[-1.0])["status"] == 0
        if version == 2:
            assert child(op="setup", tol_def=False, tol=0.0, t0=0.0, stop_def=False,
                         stop=0.0)["status"] == 0
        assert child(op="enter", tol_def=False, tol=0.0, t0=0.0, stop_def=False,
                     stop=0.0)["status"] == 0
        res = child(op="exit")
        assert res["status"] == 3
        assert len(res["log"]) == 1, res["log"]
        status, category, msg = res["log"][0]
        assert (status, category) == (3, "logStatusError")
        assert msg.startswith(f"fmi{version}ExitInitializationMode: initialisation refused: "
                              "parameter 'T_drive' = -1 s is outside the allowed range"), msg
    finally:
        assert child.close() == 0


def test_pythonfmu3_alone_logs_the_extra_line(fmu3_extracted) -> None:
    """Guards the test above: pythonfmu3's own binary (shipped next to the wrapper) logs the
    model's message and then its exception report, which the wrapper recognises and drops."""
    path = fmu3_extracted["Drive"]
    md = ET.parse(path / "modelDescription.xml").getroot()
    vr = next(v.vr for v in variables(path)[0] if v.name == "T_drive")
    inner = path / "binaries" / "x86_64-linux" / "Drive.pythonfmu3.so"
    res = subprocess.run([sys.executable, "-c", RAW3, str(inner), md.get("instantiationToken"),
                          f"{path / 'resources'}/", "1", str(vr)],
                         capture_output=True, text=True, timeout=120, check=False)
    out = json.loads(res.stdout.splitlines()[-1])
    assert out["status"][2] == 4  # pythonfmu3 calls the refusal fatal
    msgs = [m for _s, _c, m in out["log"]]
    assert len(msgs) == 2, msgs
    assert "initialisation refused" in msgs[0]
    assert msgs[1].startswith("Fatal py exception encountered: [exitInitializationMode]")
    assert ctypes.sizeof(ctypes.c_bool) == 1  # the argtypes above: fmi3Boolean is C bool
