"""The compiled runtime (Cython, pure-Python mode): what a build ships, that compiled and
interpreted FMUs compute the same results for every shipped config, and that an FMU whose
compiled modules cannot load runs its sources by itself and says so in its log."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

import cranefmu.build as build
from cranefmu.build import CompileError, build_variant, compile_support, package_tag
from cranefmu.build.compile import ext_suffix
from cranefmu.cli import main
from cranefmu.cosim.results import Results

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = sorted(p for p in (REPO / "sim_configs").glob("*.toml")
                   if not p.name.startswith("sweep"))
#: Simulated time of each config in the comparison [s]: past the load change of
#: load_pickup.toml (3 s) and well into every trajectory's first move.
COMPARE_STOP = 4.0

needs_compiler = pytest.mark.skipif(not compile_support().enabled,
                                    reason="; ".join(compile_support().notes))


def _extensions(fmu: Path) -> list[str]:
    return [n for n in zipfile.ZipFile(fmu).namelist() if n.endswith(ext_suffix())]


def test_bundle_name_covers_the_variant() -> None:
    names = {package_tag("interpreted"), package_tag("compiled cython 3.0 cc gcc -O2 .so"),
             package_tag("compiled cython 3.1 cc gcc -O2 .so")}
    assert len(names) == 3


@needs_compiler
def test_default_build_is_compiled_and_logs_it(fmu_paths, fmu_instance) -> None:
    assert package_tag() == package_tag(build_variant(True)) != package_tag("interpreted")
    for name, path in fmu_paths.items():
        shipped = _extensions(path)
        assert any(n.endswith(f"/plant{ext_suffix()}") for n in shipped), name
        inst = fmu_instance(name, f"v_{name}")
        inst.initialize()
        text = inst.messages()
        assert "runtime compiled (Cython extension modules)" in text, text
        assert "fmus.base" in text  # the binding itself runs compiled


def test_interpreted_build_ships_sources_only(interpreted_fmu_dir, fmu_paths) -> None:
    tags = set()
    for name in fmu_paths:
        path = interpreted_fmu_dir / f"{name}.fmu"
        assert _extensions(path) == []
        tags |= {n.split("/")[1] for n in zipfile.ZipFile(path).namelist()
                 if n.startswith("resources/cranefmu_")}
    assert tags == {package_tag("interpreted")}


def test_cli_build_interpreted_ships_no_extension_modules(tmp_path) -> None:
    assert main(["build", "--interpreted", "--only", "Drive", "--out", str(tmp_path)]) == 0
    assert _extensions(tmp_path / "Drive.fmu") == []


@needs_compiler
def test_a_module_cython_cannot_compile_gives_an_interpreted_build(monkeypatch, tmp_path,
                                                                   capsys) -> None:
    def refuse(pkg, support):
        raise CompileError("Cython failed on plant.py: (a construct it cannot compile)")

    monkeypatch.setattr(build, "compile_package", refuse)
    (path,) = build.build_all(tmp_path, ["Drive"])
    assert "compiling the runtime failed, building interpreted FMUs" in capsys.readouterr().err
    assert _extensions(path) == []
    with pytest.raises(CompileError):  # asked for explicitly: no silent fallback
        build.build_all(tmp_path / "c", ["Drive"], compiled=True)


@pytest.mark.slow
@needs_compiler
@pytest.mark.parametrize("config", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_compiled_and_interpreted_give_the_same_results(config, fmu_dir, interpreted_fmu_dir,
                                                        tmp_path, capsys) -> None:
    data = {}
    for variant, folder in (("compiled", fmu_dir), ("interpreted", interpreted_fmu_dir)):
        out = tmp_path / variant
        stop = COMPARE_STOP
        assert main(["run", str(config), "--fmu-dir", str(folder), "--out", str(out),
                     "--stop", str(stop), "--no-plots"]) in (0, 1), capsys.readouterr().out
        csv = Results.from_csv(out / "results.csv")
        assert csv.time[-1] == pytest.approx(stop)
        data[variant] = csv
    a, b = data["compiled"], data["interpreted"]
    assert a.columns == b.columns
    np.testing.assert_allclose(a.data, b.data, rtol=1e-12, atol=0.0)


FALLBACK_RUN = """
import sys
from pathlib import Path
sys.path.insert(0, sys.argv[2])
from fmpy import extract
from conftest import FmuInstance
inst = FmuInstance("Drive", Path(extract(sys.argv[1])), "d")
inst.initialize({"T_drive": 0.1})
for _ in range(10):
    inst.set({"F_ref": 1000.0})
    inst.step(0.01)
print(repr(inst.get(["F"])[0]))
print(inst.messages())
"""


@needs_compiler
@pytest.mark.parametrize("damage", ["broken", "other_python"])
def test_fmu_falls_back_to_its_sources(damage, fmu_paths, interpreted_fmu_dir,
                                       tmp_path) -> None:
    """A compiled module that cannot load (a damaged file) or is for another Python (its
    suffix is not this interpreter's) leaves the FMU running its sources, with the same
    results, and the log says which variant runs and why."""
    src = fmu_paths["Drive"]
    fmu = tmp_path / "Drive.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(fmu, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info.filename)
            name = info.filename
            if name.endswith(ext_suffix()):
                if damage == "broken":
                    data = b"not an ELF file"
                else:
                    name = name[: -len(ext_suffix())] + ".cpython-399-x86_64-linux-gnu.so"
            zout.writestr(name, data)
    outs = []
    for path in (fmu, interpreted_fmu_dir / "Drive.fmu"):
        # A fresh process: this one may already hold the compiled modules of the bundle.
        res = subprocess.run([sys.executable, "-c", FALLBACK_RUN, str(path),
                              str(REPO / "tests")], capture_output=True, text=True, timeout=120)
        assert res.returncode == 0, res.stderr[-3000:]
        outs.append(res.stdout)
    value, log = outs[0].split("\n", 1)
    assert value == outs[1].split("\n", 1)[0]  # same repr: bit-identical
    assert "runtime interpreted" in log
    if damage == "broken":
        assert "the compiled modules could not be loaded (ImportError" in log, log
    else:
        assert "are not for this Python" in log and ext_suffix() in log, log
