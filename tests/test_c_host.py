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


@pytest.fixture(scope="module")
def host(tmp_path_factory: pytest.TempPathFactory) -> Path:
    exe = tmp_path_factory.mktemp("c_host") / "host"
    subprocess.run([CC, "-O1", "-Wall", "-o", str(exe), str(HOST_SRC), "-ldl"], check=True,
                   capture_output=True, timeout=60)
    return exe


class Fmu:
    def __init__(self, path: Path, root: Path) -> None:
        self.dir = root / path.stem
        with zipfile.ZipFile(path) as z:
            z.extractall(self.dir)
        self.md = read_model_description(str(self.dir))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        model_id = self.md.coSimulation.modelIdentifier
        self.binary = self.dir / "binaries" / "linux64" / f"{model_id}.so"

    def run(self, host: Path, *commands: str, env: dict[str, str] | None = None,
            prefix: list[str] | None = None) -> subprocess.CompletedProcess[str]:
        """Run the host on this FMU; ``commands`` use names.

        ``env`` is the host's whole environment (default: empty); ``prefix`` goes before
        the host's command line (e.g. a mount namespace set-up, tests/test_python_search.py).
        """
        args = []
        for c in commands:
            args.extend(str(self.vr[w]) if w in self.vr else w for w in c.split())
        res = subprocess.run(
            [*(prefix or []), str(host), str(self.binary), (self.dir / "resources").as_uri(),
             self.md.guid, *args],
            env=env or {}, capture_output=True, text=True, timeout=60, check=False,
        )
        return res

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
