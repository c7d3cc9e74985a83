"""The compiled runtime (Cython, pure-Python mode): what a build ships, that it compiles once
for all FMUs of a build, that compiled and interpreted FMUs compute the same results for
every shipped config, and that an FMU whose compiled modules cannot load runs its sources by
itself and says so in its log."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

import cranefmu.build as build
import cranefmu.build.bundle as bundle_mod
from cranefmu.build import CompileError, build_variant, compile_support, package_tag
from cranefmu.build.compile import COLD_MODULES, ext_suffix
from cranefmu.cli import main
from cranefmu.cosim.checks import read_model_description
from cranefmu.cosim.fmi3slave import make_slave
from cranefmu.cosim.results import Results
from cranefmu.cosim.slave import extracted_folder
from cranefmu.cosim.system import FmuSpec

REPO = Path(__file__).resolve().parents[1]
#: Every config `cranefmu run` takes (the sweep files are `cranefmu sweep`'s).
SCENARIOS = sorted(p for p in (REPO / "sim_configs").glob("*.toml")
                   if not p.name.startswith("sweep"))

needs_compiler = pytest.mark.skipif(not compile_support().enabled,
                                    reason="; ".join(compile_support().notes))


def _extensions(fmu: Path) -> list[str]:
    return [n for n in zipfile.ZipFile(fmu).namelist() if n.endswith(ext_suffix())]


def _instantiation_log(path: Path, name: str) -> str:
    """The master's log of one instance of the FMU ``path`` after instantiation and
    initialisation (FMI 2.0 or 3.0)."""
    md = read_model_description(str(path))
    slave = make_slave(FmuSpec(name, path), md, extracted_folder(str(path)))
    try:
        slave.instantiate(0.0, 1.0)
        slave.enter_init()
        slave.exit_init()
        return "\n".join(slave.log)
    finally:
        slave.close()


def test_bundle_name_covers_the_variant() -> None:
    names = {package_tag("interpreted"), package_tag("compiled cython 3.0 cc gcc -O2 .so"),
             package_tag("compiled cython 3.1 cc gcc -O2 .so")}
    assert len(names) == 3


@needs_compiler
@pytest.mark.parametrize("fmi", [2, 3])
def test_default_build_is_compiled_and_logs_it_at_instantiation(fmi, fmu_paths,
                                                                fmu3_paths) -> None:
    assert package_tag() == package_tag(build_variant(True)) != package_tag("interpreted")
    paths = fmu_paths if fmi == 2 else fmu3_paths
    hot = {"CranePlant": "plant_dynamics", "CraneController": "control.controller",
           "CraneTrajectory": "trajectory", "Drive": "drive"}
    for name, path in paths.items():
        shipped = _extensions(path)
        assert any(n.endswith(f"/plant{ext_suffix()}") for n in shipped), name
        assert not any(n.endswith(f"/params{ext_suffix()}") for n in shipped)  # cold
        log = _instantiation_log(path, f"v{fmi}_{name}")
        assert "runtime compiled (Cython extension modules)" in log, log
        assert hot[name] in log and "fmus.common" in log, log


@pytest.mark.parametrize("fmi", [2, 3])
def test_interpreted_build_ships_sources_only_and_logs_it(fmi, interpreted_fmu_dir) -> None:
    folder = interpreted_fmu_dir if fmi == 2 else interpreted_fmu_dir / "fmi3"
    tags = set()
    for path in sorted(folder.glob("*.fmu")):
        assert _extensions(path) == []
        tags |= {n.split("/")[1] for n in zipfile.ZipFile(path).namelist()
                 if n.startswith("resources/cranefmu_")}
    assert tags == {package_tag("interpreted")}
    log = _instantiation_log(folder / "Drive.fmu", f"i{fmi}")
    assert "runtime interpreted (built without compiled modules)" in log, log


def test_cli_build_interpreted_ships_no_extension_modules(tmp_path) -> None:
    assert main(["build", "--interpreted", "--only", "Drive", "--out", str(tmp_path)]) == 0
    assert _extensions(tmp_path / "Drive.fmu") == []
    assert _extensions(tmp_path / "fmi3" / "Drive.fmu") == []


@needs_compiler
def test_one_build_compiles_the_runtime_once_for_all_its_fmus(monkeypatch, tmp_path) -> None:
    calls = []
    compile_package = bundle_mod.compile_package

    def counted(pkg, support):
        calls.append(pkg.name)
        return compile_package(pkg, support)

    monkeypatch.setattr(bundle_mod, "compile_package", counted)
    paths = build.build_all(tmp_path, ["Drive", "CranePlant"])
    assert len(paths) == 4 and calls == [package_tag()]  # 2 models x FMI 2.0 and 3.0
    modules = {n.split("/", 2)[2] for p in paths for n in _extensions(p)}
    assert f"plant{ext_suffix()}" in modules
    assert not {m.removesuffix(ext_suffix()) + ".py" for m in modules} & COLD_MODULES


@needs_compiler
def test_a_module_cython_cannot_compile_gives_an_interpreted_build(monkeypatch, tmp_path,
                                                                   capsys) -> None:
    def refuse(pkg, support):
        raise CompileError("Cython failed on plant.py: (a construct it cannot compile)")

    monkeypatch.setattr(bundle_mod, "compile_package", refuse)
    paths = build.build_all(tmp_path, ["Drive"])
    assert "compiling the runtime failed, building interpreted FMUs" in capsys.readouterr().err
    assert [_extensions(p) for p in paths] == [[], []]
    with pytest.raises(CompileError):  # asked for explicitly: no silent fallback
        build.build_all(tmp_path / "c", ["Drive"], compiled=True)


@pytest.mark.slow
@needs_compiler
@pytest.mark.parametrize("config", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_compiled_and_interpreted_give_the_same_results(config, fmu_dir, interpreted_fmu_dir,
                                                        tmp_path, capsys) -> None:
    """Every shipped config, its whole length: results.csv within 1e-12 relative (the C code
    rounds as Python does, see src/cranefmu/build/compile.py; measured bit-identical)."""
    data = {}
    for variant, folder in (("compiled", fmu_dir), ("interpreted", interpreted_fmu_dir)):
        out = tmp_path / variant
        rc = main(["run", str(config), "--fmu-dir", str(folder), "--out", str(out),
                   "--no-plots"])
        assert rc in (0, 1), capsys.readouterr().out  # 1: a limit not met, the run complete
        data[variant] = Results.from_csv(out / "results.csv")
    a, b = data["compiled"], data["interpreted"]
    assert a.columns == b.columns and a.data.shape == b.data.shape
    assert a.data.shape[0] > 1000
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


def _damaged(src: Path, dest: Path, damage: str) -> Path:
    """A copy of the FMU ``src`` whose compiled modules are ``broken`` (not ELF files) or
    for ``other_python`` (another interpreter's suffix), or unchanged (``none``)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info.filename)
            name = info.filename
            if name.endswith(ext_suffix()) and damage != "none":
                if damage == "broken":
                    data = b"not an ELF file"
                else:
                    name = name[: -len(ext_suffix())] + ".cpython-399-x86_64-linux-gnu.so"
            zout.writestr(name, data)
    return dest


@needs_compiler
@pytest.mark.parametrize("damage", ["none", "broken", "other_python"])
def test_fmu_falls_back_to_its_sources(damage, fmu_paths, interpreted_fmu_dir,
                                       tmp_path) -> None:
    """A compiled module that cannot load (a damaged file) or is for another Python (its
    suffix is not this interpreter's) leaves the FMU running its sources, with the same
    results, and the FMU's log says which variant runs and why."""
    fmu = _damaged(fmu_paths["Drive"], tmp_path / "Drive.fmu", damage)
    outs = []
    for path in (fmu, interpreted_fmu_dir / "Drive.fmu"):
        # A fresh process: this one may already hold the compiled modules of the bundle.
        res = subprocess.run([sys.executable, "-c", FALLBACK_RUN, str(path),
                              str(REPO / "tests")], capture_output=True, text=True, timeout=120)
        assert res.returncode == 0, res.stderr[-3000:]
        outs.append(res.stdout)
    value, log = outs[0].split("\n", 1)
    assert value == outs[1].split("\n", 1)[0]  # same repr: bit-identical
    assert "runtime interpreted (built without compiled modules)" in outs[1]
    if damage == "none":
        assert "runtime compiled (Cython extension modules)" in log, log
    elif damage == "broken":
        assert "runtime interpreted: the compiled modules could not be loaded " \
               "(ImportError" in log, log
    else:
        assert "are not for this Python" in log and ext_suffix() in log, log


FALLBACK_RUN3 = """
import sys
from cranefmu.cosim.checks import read_model_description
from cranefmu.cosim.fmi3slave import make_slave
from cranefmu.cosim.slave import extracted_folder
from cranefmu.cosim.system import FmuSpec
path = sys.argv[1]
s = make_slave(FmuSpec("d3", path), read_model_description(path), extracted_folder(path))
s.instantiate(0.0, 1.0)
s.enter_init()
s.exit_init()
print("\\n".join(s.log))
"""


@needs_compiler
def test_fmi3_fmu_falls_back_to_its_sources(fmu3_paths, tmp_path) -> None:
    fmu = _damaged(fmu3_paths["Drive"], tmp_path / "Drive.fmu", "broken")
    res = subprocess.run([sys.executable, "-c", FALLBACK_RUN3, str(fmu)], capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-3000:]
    assert "runtime interpreted: the compiled modules could not be loaded " \
           "(ImportError" in res.stdout, res.stdout


BUILD_WHILE_LOADED = """
import sys, tempfile
from cranefmu.build import build_all
from cranefmu.cosim.checks import read_model_description
from cranefmu.cosim.fmi3slave import make_slave
from cranefmu.cosim.slave import extracted_folder
from cranefmu.cosim.system import FmuSpec
path = sys.argv[1]
def instance(k):
    s = make_slave(FmuSpec(f"d{k}", path), read_model_description(path), extracted_folder(path))
    s.instantiate(0.0, 1.0)
    s.enter_init()
    s.exit_init()
    return s
first = instance(0)
build_all(tempfile.mkdtemp(), ["Drive"])  # the same bundle, built while it is loaded
for s in [first, *[instance(k) for k in (1, 2, 3)]]:  # more than the wrapper's pool reuses
    print(s.log[0])
"""


@needs_compiler
def test_building_while_an_fmu_of_the_bundle_is_loaded_keeps_it_compiled(fmu_paths) -> None:
    """The builder imports the bundle it builds; an FMU of that bundle already running in the
    process keeps its modules (dropping them from sys.modules mixed freshly imported sources
    with compiled modules Python never loads twice)."""
    res = subprocess.run([sys.executable, "-c", BUILD_WHILE_LOADED, str(fmu_paths["Drive"])],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    lines = res.stdout.strip().splitlines()
    assert len(lines) == 4
    assert all("runtime compiled (Cython extension modules): 3 modules (drive, fmus.common, "
               "fmus.drive_fmu)" in line for line in lines), lines
