"""The FMUs in a plain C host (tests/c_host/host.c): no Python in the process, no preload,
an empty environment. The native wrapper must load libpython itself, forward every call
and report refusals as fmi2Error (3) with the message in the log callback."""

from __future__ import annotations

import math
import platform
import re
import shutil
import subprocess
import zipfile
from pathlib import Path
from typing import Any

import pytest
from fmpy import read_model_description

HOST_SRC = Path(__file__).parent / "c_host" / "host.c"
CC = shutil.which("gcc") or shutil.which("cc")
pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler (gcc/cc) to build the C host")


def compile_c(src: Path, exe: Path, *flags: str, libs: tuple[str, ...] = ("-ldl",)) -> Path:
    """Compile the C program ``src`` into ``exe`` (``-O1 -Wall``, then ``flags``)."""
    subprocess.run([CC, "-O1", "-Wall", *flags, "-o", str(exe), str(src), *libs], check=True,
                   capture_output=True, timeout=60)
    return exe


@pytest.fixture(scope="module")
def host(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return compile_c(HOST_SRC, tmp_path_factory.mktemp("c_host") / "host")


class Fmu:
    """An extracted FMI 2.0 FMU run by the C host (tests/test_fmi3.py's Fmu3: FMI 3.0)."""

    #: Seconds one host run may take.
    TIMEOUT = 60

    def __init__(self, path: Path, root: Path) -> None:
        self.dir = root / path.stem
        with zipfile.ZipFile(path) as z:
            z.extractall(self.dir)
        self.md = read_model_description(str(self.dir))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        model_id = self.md.coSimulation.modelIdentifier
        self.binary = self.dir / "binaries" / "linux64" / f"{model_id}.so"
        # The host's resource location and instantiation token arguments.
        self.resources = (self.dir / "resources").as_uri()
        self.token = self.md.guid

    def run(self, host: Path, *commands: str, env: dict[str, str] | None = None,
            prefix: list[str] | None = None) -> subprocess.CompletedProcess[str]:
        """Run the host on this FMU; ``commands`` use names.

        ``env`` is the host's whole environment (default: empty); ``prefix`` goes before
        the host's command line (e.g. a mount namespace set-up, tests/test_python_search.py).
        """
        args = []
        for c in commands:
            args.extend(str(self.vr[w]) if w in self.vr else w for w in c.split())
        return subprocess.run(
            [*(prefix or []), str(host), str(self.binary), self.resources, self.token, *args],
            env=env or {}, capture_output=True, text=True, timeout=self.TIMEOUT, check=False)

    def values(self, out: str) -> dict[str, list[float]]:
        names = {str(vr): n for n, vr in self.vr.items()}
        vals: dict[str, list[float]] = {}
        for m in re.finditer(r"^value (\d+) (\S+) status (\d+)$", out, re.M):
            assert m.group(3) == "0", out
            vals.setdefault(names[m.group(1)], []).append(float(m.group(2)))
        return vals


@pytest.fixture(scope="module")
def fmus(fmu_paths, tmp_path_factory) -> dict[str, Fmu]:
    root = tmp_path_factory.mktemp("c_host_fmus")
    return {name: Fmu(p, root) for name, p in fmu_paths.items()}


def statuses(out: str) -> list[tuple[str, int]]:
    return [(m.group(1), int(m.group(2))) for m in re.finditer(r"^status (\w+) (\d+)", out, re.M)]


def run_every_fmu(host: Path, fmus: dict[str, Fmu], **run_args: Any) -> dict[str, str]:
    """Instantiate, initialise, step 10 default steps, read every output and free each FMU
    (``run_args`` go to :meth:`Fmu.run`); assert that all of it worked. Returns each host
    output."""
    out = {}
    for name, fmu in fmus.items():
        outputs = [v.name for v in fmu.md.modelVariables if v.causality == "output"]
        h = float(fmu.md.defaultExperiment.stepSize)
        res = fmu.run(host, "init 0", f"step 10 {h}", "get " + " ".join(outputs), "end",
                      **run_args)
        assert res.returncode == 0, f"{name}: {res.stdout}{res.stderr}"
        assert "instantiate ok" in res.stdout and "freed" in res.stdout, res.stdout
        assert all(s == 0 for _, s in statuses(res.stdout)), res.stdout
        vals = fmu.values(res.stdout)
        assert set(vals) == set(outputs)
        assert all(math.isfinite(v[0]) for v in vals.values()), vals
        out[name] = res.stdout
    return out


def test_every_fmu_runs_in_a_c_host_without_python(host, fmus) -> None:
    out = run_every_fmu(host, fmus)
    # The log says which Python the wrapper uses: with an empty environment, the build's.
    for text in out.values():
        assert f"cranefmu: using Python {platform.python_version()} (" in text, text


def test_drive_follows_the_first_order_lag(host, fmus) -> None:
    d = fmus["Drive"]
    res = d.run(host, "set T_drive 0.05", "set dF_max 1e9", "set F_ref 1000", "init 0",
                "step 10 0.01", "get F", "step 10 0.01", "get F", "end")
    assert res.returncode == 0, res.stdout + res.stderr
    F = d.values(res.stdout)["F"]
    assert F == pytest.approx([1000 * (1 - math.exp(-0.1 / 0.05)),
                               1000 * (1 - math.exp(-0.2 / 0.05))], rel=1e-12)


def test_plant_hoist_pays_out_rope_and_the_load_hangs(host, fmus) -> None:
    p = fmus["CranePlant"]
    res = p.run(host, "init 0", "get F_rope z_load l_rope", "set v_hoist_ref 0.2",
                "step 100 0.01", "get l_rope z_load F_rope x_load", "end")
    assert res.returncode == 0, res.stdout + res.stderr
    v = p.values(res.stdout)
    m_g = 2100.0 * 9.81  # default load hanging at rest: rope force = weight
    assert v["F_rope"][0] == pytest.approx(m_g, rel=1e-3)
    assert v["z_load"][0] == pytest.approx(-2.0, abs=1e-9)
    # Hoist speed loop with T_hoist = 0.05 s: rope paid out after 1 s at 0.2 m/s is
    # 0.2 (1 - T (1 - e^(-1/T))) m, less a small droop from hoist friction.
    paid = 0.2 * (1.0 - 0.05 * (1.0 - math.exp(-1.0 / 0.05)))
    assert v["l_rope"][1] == pytest.approx(2.0 + paid, abs=5e-3)
    assert v["z_load"][1] == pytest.approx(-v["l_rope"][1], abs=1e-6)
    assert v["F_rope"][1] == pytest.approx(m_g, rel=0.02)
    assert v["x_load"][0] == pytest.approx(4.0, abs=1e-9)


def test_errors_give_status_3_and_reach_the_log_callback(host, fmus) -> None:
    d = fmus["Drive"]
    res = d.run(host, "init 0", "set F_ref 100", "step 3 0.01", "set F_ref nan", "step 1 0.01",
                "set F_max 1", "end")
    assert res.returncode == 0, res.stdout + res.stderr
    st = statuses(res.stdout)
    assert ("doStep", 3) in st  # refused step: fmi2Error, not fmi2Discard (2)
    assert st[-2:] == [("setReal", 3), ("terminate", 0)]  # refused parameter: not fmi2Fatal
    logs = re.findall(r"^log (\d) (\S*) (.*)$", res.stdout, re.M)
    step_msg = [m for s, c, m in logs if "F_ref" in m]
    assert step_msg and "t = 0.03" in step_msg[0] and "nan" in step_msg[0]
    param_msg = [(s, c, m) for s, c, m in logs if "F_max" in m]
    assert param_msg and param_msg[0][0] == "3" and param_msg[0][1] == "logStatusError"
    assert "freed" in res.stdout


def test_refused_initialisation_then_a_fresh_instance(host, fmus) -> None:
    d = fmus["Drive"]
    res = d.run(host, "set T_drive -1", "init 0", "new", "set F_ref 10", "init 0",
                "step 1 0.01", "get F", "new", "init 0", "step 1 0.01", "end")
    assert res.returncode == 0, res.stdout + res.stderr
    st = statuses(res.stdout)
    assert ("exitInitializationMode", 3) in st
    assert "T_drive" in res.stdout and "[0, 10]" in res.stdout
    assert res.stdout.count("instantiate ok") == 3
    assert d.values(res.stdout)["F"] == [pytest.approx(10 * (1 - math.exp(-1.0)), rel=1e-12)]
    assert st[-1] == ("terminate", 0)


def test_fmu_state_in_the_c_host(host, fmus) -> None:
    d = fmus["Drive"]
    res = d.run(host, "set F_ref 500", "init 0", "step 5 0.01", "save", "step 5 0.01", "get F",
                "restore", "step 5 0.01", "get F", "end")
    assert res.returncode == 0, res.stdout + res.stderr
    F = d.values(res.stdout)["F"]
    assert F[0] == F[1] == pytest.approx(500 * (1 - math.exp(-10.0)), rel=1e-12)


def test_repeated_refusals_leave_the_process_intact(host, fmus) -> None:
    """Refused calls (Python exceptions in pythonfmu's C layer), a fresh instance and process
    exit: no crash, no heap corruption reported by glibc at exit (exit code 0)."""
    name = "CranePlant" if "CranePlant" in fmus else "Drive"
    f = fmus[name]
    first_param = next(v.name for v in f.md.modelVariables if v.causality == "parameter"
                       and v.type == "Real" and v.variability == "fixed")
    res = f.run(host, "init 0", f"set {first_param} 1", f"set {first_param} 2",
                f"set {first_param} 3", "step 2 0.001", "new", "init 0", "step 2 0.001", "end")
    assert res.returncode == 0, res.stdout + res.stderr
    st = statuses(res.stdout)
    assert [s for n, s in st if n == "setReal"] == [3, 3, 3]
    assert st[-1] == ("terminate", 0)
    assert "corrupted" not in res.stderr and "double free" not in res.stderr


def test_worst_cases_are_refused_without_python_in_the_host(host, fmus) -> None:
    """Garbage FMU state three times in a row (the crash pythonfmu alone had on the second),
    a bit-flipped and a truncated state, a NaN time, a set on an output, an unknown value
    reference, the wrong type: each fmi2Error (3) with exactly one message naming the
    function and the variable; afterwards the instance steps on from the saved state
    bit-identically, and an error with logging off still reaches the logger."""
    d = fmus["Drive"]
    common = ("set F_ref 300", "init 0", "step 5 0.01", "save", "serialize", "step 3 0.01",
              "get F")
    res = d.run(host, *common, "deserialize garbage", "deserialize garbage",
                "deserialize garbage", "deserialize flip", "deserialize short",
                "stepat nan 0.01", "stepat 0.08 nan", "stepat 0.5 0.01", "set F 1.5",
                "set 9999 1", "get 9999", "setint T_drive 1", "deserialize good", "restore",
                "step 3 0.01", "get F", "newquiet", "set T_drive -1", "init 0", "end")
    assert res.returncode == 0, res.stdout + res.stderr
    st = statuses(res.stdout)
    refused = [s for s in st if s[1] != 0]
    assert refused == [("deSerializeFMUstate", 3)] * 5 + [("doStep", 3)] * 3 + [
        ("setReal", 3), ("setReal", 3), ("setInteger", 3), ("exitInitializationMode", 3),
        ("terminate", 3)], res.stdout
    errors = re.findall(r"^log 3 logStatusError (.*)$", res.stdout, re.M)
    assert len(errors) == 14, errors  # one message per refusal (the get's included)
    expect = ["fmi2DeSerializeFMUstate: the bytes are not a serialized cranefmu FMU state"] * 3 + [
        "fmi2DeSerializeFMUstate: checksum mismatch",
        "fmi2DeSerializeFMUstate: 20",
        "fmi2DoStep: currentCommunicationPoint = nan",
        "fmi2DoStep: communicationStepSize = nan",
        "fmi2DoStep: currentCommunicationPoint = 0.5 s, but the FMU is at t = 0.08",
        f"fmi2SetReal: variable 'F' (vr {d.vr['F']}) = 1.5 may not be set in state "
        "stepComplete: it is an output",
        "fmi2SetReal: unknown value reference 9999 = 1",
        "fmi2GetReal: unknown value reference 9999",
        f"fmi2SetInteger: variable 'T_drive' (vr {d.vr['T_drive']}) = 1 is a Real, not an "
        "Integer",
        "fmi2ExitInitializationMode: initialisation refused: parameter 'T_drive' = -1",
        "fmi2Terminate: not allowed in state error"]
    for got, want in zip(errors, expect, strict=True):
        assert got.startswith(want) or (want.endswith(": 20") and "truncated" in got), (got, want)
    assert "py exception" not in res.stdout and "PyObject" not in res.stdout
    F = re.findall(rf"^value {d.vr['F']} (\S+) status 0$", res.stdout, re.M)
    assert len(F) == 2 and F[0] == F[1]  # rerun from the deserialised state: bit-identical


KEEP_SRC = Path(__file__).parent / "c_host" / "keep.c"


def test_threads_reset_reload_and_two_fmus_stay_bit_identical(fmus, tmp_path) -> None:
    """tests/c_host/keep.c: 2 and 4 instances stepped concurrently from pthreads, one
    instance called from a new thread for every call, a free without terminate, reset and
    rerun, dlclose/dlopen and rerun, and a second FMU interleaved with the first: every
    run's outputs hash equal to the plain run's, bit for bit."""
    exe = compile_c(KEEP_SRC, tmp_path / "keep", libs=("-ldl", "-lpthread"))

    def args(f: Fmu, input_name: str | None, value: float) -> list[str]:
        outs = ",".join(str(v.valueReference) for v in f.md.modelVariables
                        if v.causality == "output")
        return [str(f.binary), (f.dir / "resources").as_uri(), f.md.guid, outs,
                str(f.vr[input_name]) if input_name else "-1", repr(value)]

    a, b = fmus["CraneTrajectory"], fmus["Drive"]
    res = subprocess.run([str(exe), *args(a, None, 0.0), *args(b, "F_ref", 500.0), "150",
                          "0.01"], env={}, capture_output=True, text=True, timeout=300,
                         check=False)
    assert res.returncode == 0 and res.stdout.endswith("done\n"), res.stdout + res.stderr
    seen: dict[str, list[str]] = {}
    for line in res.stdout.splitlines():
        key, _, value = line.partition(" ")
        seen.setdefault(key, []).append(value)
    assert "log" not in seen, res.stdout  # no warning or error anywhere
    hashes = {k: v[0] for k, v in seen.items() if k in ("plain", "B")}
    for key in ("free_early", "reset", "thread2", "thread4", "hopping", "reloaded", "mixed"):
        assert seen[key] == [hashes["plain"]] * len(seen[key]), (key, res.stdout)
    assert len(seen["thread2"]) == 2 and len(seen["thread4"]) == 4
    assert seen["B_mixed"] == [hashes["B"]]
    assert hashes["plain"] != hashes["B"]


def test_instantiate_with_another_fmus_guid_is_refused(host, fmus) -> None:
    d = fmus["Drive"]
    res = subprocess.run([str(host), str(d.binary), (d.dir / "resources").as_uri(),
                          fmus["CranePlant"].md.guid, "end"], env={}, capture_output=True,
                         text=True, timeout=60, check=False)
    assert res.returncode == 5 and "instantiate null" in res.stdout, res.stdout + res.stderr
    assert re.search(r"^log 3 logStatusError fmi2Instantiate: GUID '[^']+' does not match "
                     rf"this FMU's '{d.md.guid}'", res.stdout, re.M), res.stdout
