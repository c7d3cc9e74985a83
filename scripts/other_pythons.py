"""Run every FMU in the C host (tests/c_host/host.c) under other Pythons than the build's.

usage: .venv/bin/python scripts/other_pythons.py ENV...

Each ENV is a virtual environment or an installation prefix whose ``bin/python3`` has
numpy. The FMUs are built by this checkout's Python; each one is then run in the C host
with ``CRANEFMU_LIBPYTHON`` set to ENV's libpython (and ``VIRTUAL_ENV`` to ENV when it is
a virtual environment): instantiate, initialise, 200 default steps, read every output,
save the FMU state, 50 steps, restore, 50 steps, read again. Prints per ENV and FMU
whether all calls returned fmi2OK and the largest relative difference of the outputs from
the build Python's run (numpy versions may round differently in the last bits).
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

from fmpy import read_model_description

from cranefmu.build import build_all

REPO = Path(__file__).resolve().parents[1]
SYSCONFIG = ("import sys, sysconfig as s, numpy; print(s.get_config_var('LIBDIR')); "
             "print(s.get_config_var('MULTIARCH') or ''); print(s.get_config_var('INSTSONAME')); "
             "print(sys.version.split()[0]); print(numpy.__version__)")


def libpython_of(env: Path) -> tuple[str, str, str]:
    """(libpython path, Python version, numpy version) of ``env/bin/python3``."""
    out = subprocess.run([str(env / "bin" / "python3"), "-c", SYSCONFIG], capture_output=True,
                         text=True, check=True).stdout.splitlines()
    libdir, multiarch, soname, version, numpy_version = out
    for cand in (Path(libdir) / soname, Path(libdir) / multiarch / soname):
        if cand.exists():
            return str(cand), version, numpy_version
    raise SystemExit(f"{env}: no shared libpython ({libdir}/{soname})")


def run(host: Path, unzipped: Path, env: dict[str, str]) -> tuple[bool, list[float], str]:
    md = read_model_description(str(unzipped))
    outputs = [str(v.valueReference) for v in md.modelVariables if v.causality == "output"]
    h = md.defaultExperiment.stepSize
    binary = unzipped / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    cmd = [str(host), str(binary), (unzipped / "resources").as_uri(), md.guid, "init", "0",
           "step", "200", str(h), "get", *outputs, "save", "step", "50", str(h), "restore",
           "step", "50", str(h), "get", *outputs, "end"]
    res = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120, check=False)
    ok = res.returncode == 0 and all(s == "0" for s in re.findall(r"status (\d+)", res.stdout))
    values = [float(v) for v in re.findall(r"^value \d+ (\S+) status", res.stdout, re.M)]
    return ok, values, res.stdout


def main(envs: list[str]) -> int:
    cc = shutil.which("gcc") or shutil.which("cc")
    if not envs or cc is None:
        print(__doc__)
        return 2
    with tempfile.TemporaryDirectory(prefix="cranefmu_other_pythons_") as tmp:
        t = Path(tmp)
        host = t / "host"
        subprocess.run([cc, "-O1", "-o", str(host), str(REPO / "tests/c_host/host.c"), "-ldl"],
                       check=True)
        fmus = {}
        for path in build_all(t / "fmus"):
            zipfile.ZipFile(path).extractall(t / path.stem)
            fmus[path.stem] = t / path.stem
        reference = {}
        for name, unzipped in fmus.items():
            ok, values, out = run(host, unzipped, {})
            assert ok, out
            reference[name] = values
        print(f"build Python {sys.version.split()[0]}: every FMU ok (reference)")
        failed = 0
        for e in map(Path, envs):
            lib, version, numpy_version = libpython_of(e)
            env = {"CRANEFMU_LIBPYTHON": lib}
            if (e / "pyvenv.cfg").exists():
                env["VIRTUAL_ENV"] = str(e)
            for name, unzipped in fmus.items():
                ok, values, out = run(host, unzipped, env)
                ok = ok and f"cranefmu: using Python {version} (" in out  # that one, really
                ref = reference[name]
                diff = max((abs(a - b) / max(abs(b), 1e-300) for a, b in zip(values, ref,
                                                                            strict=False)),
                           default=float("nan")) if len(values) == len(ref) else float("nan")
                failed += not ok
                print(f"Python {version} numpy {numpy_version} ({lib}): {name}: "
                      f"{'ok' if ok else 'FAILED'}, max relative difference {diff:.1e}")
                if not ok:
                    print(out)
        return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
