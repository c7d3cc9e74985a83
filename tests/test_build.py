"""The builder: bundle naming, isolation of two builds in one process, FMU contents, units."""

from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest
from fmpy.validation import validate_fmu

import cranefmu.build as build
from cranefmu.build import (
    RUNTIME_DIR,
    available_fmus,
    bundled_files,
    package_tag,
    parse_unit,
    patch_model_description,
)
from cranefmu.build.compile import compiled_sources, ext_suffix
from cranefmu.runtime.params import ParamSpec, VarSpec

LAG_LINE = "(1.0 - math.exp(-h / self.T_drive))"


def copy_package(root: Path, patch: bool) -> Path:
    """A copy of the package under ``root/src``; with ``patch`` the drive lag runs twice as fast."""
    dst = root / "src" / "cranefmu"
    shutil.copytree(RUNTIME_DIR.parent, dst, ignore=shutil.ignore_patterns("__pycache__"))
    if patch:
        drive = dst / "runtime" / "drive.py"
        text = drive.read_text()
        assert LAG_LINE in text
        drive.write_text(text.replace(LAG_LINE, "(1.0 - math.exp(-2.0 * h / self.T_drive))"))
    return root / "src"


def in_copy(src: Path, code: str) -> str:
    """Run ``code`` in a fresh Python that imports cranefmu from ``src``."""
    env = dict(os.environ, PYTHONPATH=str(src))
    res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=120, check=False)
    assert res.returncode == 0, res.stderr
    return res.stdout.strip()


TAG_CODE = ("import cranefmu, cranefmu.build as b; "
            "print(cranefmu.__file__); print(b.package_tag())")


def test_bundle_name_depends_on_source_content_only(tmp_path: Path) -> None:
    same_file, same_tag = in_copy(copy_package(tmp_path / "a", patch=False), TAG_CODE).split()
    other_file, other_tag = in_copy(copy_package(tmp_path / "b", patch=True), TAG_CODE).split()
    assert same_file.startswith(str(tmp_path / "a")) and other_file.startswith(str(tmp_path / "b"))
    assert same_tag == package_tag()  # same content elsewhere: same name, shared copy
    assert other_tag != package_tag()  # one changed constant: a different name
    assert other_tag.startswith("cranefmu_0_1_0_")


def test_two_builds_in_one_process_each_run_their_own_code(fmu_paths, tmp_path: Path,
                                                           fmu_instance, monkeypatch) -> None:
    out = tmp_path / "out"
    in_copy(copy_package(tmp_path / "b", patch=True),
            f"import cranefmu.build as b; b.build_fmu('Drive', {str(out)!r}, compiled=False)")
    patched = out / "Drive.fmu"
    assert validate_fmu(str(patched)) == []

    from fmpy import extract

    from conftest import FmuInstance

    new = FmuInstance("Drive", Path(extract(str(patched), str(tmp_path / "x"))), "patched")
    old = fmu_instance("Drive", "original")  # the session's build of this checkout
    try:
        T, h = 0.1, 0.01
        for inst in (old, new):
            inst.initialize({"T_drive": T})
        for _ in range(10):
            for inst in (old, new):
                inst.set({"F_ref": 1000.0})
                inst.step(h)
        # Interleaved in one process, each FMU runs the drive model it was built from.
        assert old.get(["F"])[0] == pytest.approx(1000 * (1 - math.exp(-0.1 / T)), rel=1e-12)
        assert new.get(["F"])[0] == pytest.approx(1000 * (1 - math.exp(-0.2 / T)), rel=1e-12)
        tags = {m.split(".")[0] for m in sys.modules if m.startswith("cranefmu_")}
        assert package_tag() in tags and len(tags) >= 2
    finally:
        new.free()


def test_fmus_sharing_a_bundle_survive_deleted_extractions(fmu_paths) -> None:
    """fmpy's simulate_fmu deletes each FMU's extraction afterwards; a later, different FMU
    with the same bundle must still import its own modules (fresh process: nothing cached)."""
    names = sorted(fmu_paths)
    assert len(names) >= 2
    code = (
        "import sys\n"
        "from fmpy import simulate_fmu\n"
        "for path in sys.argv[1:] * 2:\n"
        "    r = simulate_fmu(path, stop_time=0.02, step_size=0.01)\n"
        "    print(len(r))\n"
    )
    res = subprocess.run([sys.executable, "-c", code, *(str(fmu_paths[n]) for n in names)],
                         capture_output=True, text=True, timeout=120, check=False)
    assert res.returncode == 0, res.stderr[-3000:]
    rows = res.stdout.split()
    assert len(rows) == 2 * len(names) and all(int(r) > 1 for r in rows)


def test_fmu_contains_only_what_it_needs(fmu_paths) -> None:
    tag = package_tag()
    expected_py = {f"resources/{tag}/{p.relative_to(RUNTIME_DIR).as_posix()}"
                   for p in bundled_files()}
    if build.compile_support().enabled:  # the session's build ships them compiled too
        expected_py |= {f"resources/{tag}/{p.relative_to(RUNTIME_DIR).with_suffix('').as_posix()}"
                        f"{ext_suffix()}" for p in compiled_sources(RUNTIME_DIR)}
    for name, path in fmu_paths.items():
        names = set(zipfile.ZipFile(path).namelist())
        bundled = {n for n in names if n.startswith(f"resources/{tag}/")}
        assert bundled == expected_py, name
        assert not any("__pycache__" in n or n.endswith((".pyc", ".c")) for n in names), name
        top = {n.split("/")[1] for n in names if n.startswith("resources/")}
        entry = [n for n in top if n.endswith(".py")]
        assert top == {tag, "pythonfmu", "slavemodule.txt", *entry} and len(entry) == 1
        binaries = {n for n in names if n.startswith("binaries/")}
        assert binaries <= {f"binaries/linux64/{name}.so", f"binaries/linux64/{name}.pythonfmu.so",
                            f"binaries/linux64/{name}.variables", f"binaries/win64/{name}.dll"}
        assert f"binaries/linux64/{name}.so" in binaries
        others = names - bundled - binaries - {"modelDescription.xml"}
        assert all(n.startswith("resources/") for n in others), others


def test_bundled_files_exclude_master_side_tools() -> None:
    rel = {p.relative_to(RUNTIME_DIR).as_posix() for p in bundled_files()}
    assert not any(r.startswith(("cosim/", "build/", "cli", "sweep", "tools/")) for r in rel)
    assert {"__init__.py", "errors.py", "params.py", "fmus/base.py"} <= rel


@pytest.mark.parametrize(("text", "exps", "factor"), [
    ("N", {"kg": 1, "m": 1, "s": -2}, 1.0),
    ("N/(m/s)", {"kg": 1, "s": -1}, 1.0),
    ("N*m/rad", {"kg": 1, "m": 2, "s": -2, "rad": -1}, 1.0),
    ("N*m*s/rad", {"kg": 1, "m": 2, "s": -1, "rad": -1}, 1.0),
    ("m/s²", {"m": 1, "s": -2}, 1.0),
    ("m/s^2", {"m": 1, "s": -2}, 1.0),
    ("m/s3", {"m": 1, "s": -3}, 1.0),
    ("1/s", {"s": -1}, 1.0),
    ("1", {}, 1.0),
    ("kg m^2", {"kg": 1, "m": 2}, 1.0),
    ("J/kg/K", {"m": 2, "s": -2, "K": -1}, 1.0),
    ("kN", {"kg": 1, "m": 1, "s": -2}, 1000.0),
    ("deg/s", {"rad": 1, "s": -1}, math.pi / 180),
])
def test_unit_parser(text: str, exps: dict[str, int], factor: float) -> None:
    d = parse_unit(text)
    assert dict(zip(build.BASE_UNITS, d.exponents, strict=True)) == {
        b: exps.get(b, 0) for b in build.BASE_UNITS}
    assert d.factor == pytest.approx(factor, rel=1e-15)


@pytest.mark.parametrize("bad", ["furlong", "m/", "(m/s", "m^x", ""])
def test_unit_parser_refuses_bad_units(bad: str) -> None:
    with pytest.raises(ValueError, match="unit"):
        parse_unit(bad)


def test_real_without_unit_is_a_build_error(fmu_paths) -> None:
    xml = zipfile.ZipFile(fmu_paths["Drive"]).read("modelDescription.xml")

    class NoUnit:
        DEFAULT_STEP, DEFAULT_STOP = 1e-3, 1.0

        @classmethod
        def variable_specs(cls):
            return {"T_drive": ParamSpec("T_drive", 0.01, "", "lag"),
                    "F": VarSpec("F", "N", "force")}

    with pytest.raises(ValueError, match="'dF_max'|'T_drive'"):
        patch_model_description(xml, NoUnit, "tag", native=True)


def test_patching_is_idempotent(fmu_paths) -> None:
    from cranefmu.runtime.fmus import fmu_class

    Drive = fmu_class("Drive")

    xml = zipfile.ZipFile(fmu_paths["Drive"]).read("modelDescription.xml")
    twice = patch_model_description(xml, Drive, package_tag(), native=True)
    a, b = ET.fromstring(xml), ET.fromstring(twice)
    assert len(a.findall("UnitDefinitions")) == len(b.findall("UnitDefinitions")) == 1
    assert len(b.find("ModelStructure").find("Outputs")) == 1
    assert b.get("description") == a.get("description")
    assert b.find("DefaultExperiment").attrib == a.find("DefaultExperiment").attrib


def test_the_pythonfmu_pin_of_the_project_is_the_version_the_build_requires() -> None:
    pyproject = (Path(__file__).resolve().parents[1] / "pyproject.toml").read_text()
    pins = re.findall(r'"pythonfmu\s*([=<>!~]=?)\s*([^"]+)"', pyproject)
    assert pins == [("==", build.PYTHONFMU_VERSION)]


def test_build_refuses_another_pythonfmu(monkeypatch, tmp_path: Path) -> None:
    import pythonfmu

    monkeypatch.setattr(pythonfmu, "__version__", "0.6.9")
    with pytest.raises(RuntimeError, match="0.7.0"):
        build.build_fmu("Drive", tmp_path)


def test_without_a_compiler_the_plain_fmu_is_built_and_explained(monkeypatch, tmp_path: Path,
                                                                 capsys) -> None:
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setattr(shutil, "which", lambda name: None)
    support = build.native_support()
    assert not support.enabled
    notes = " ".join(support.notes)
    assert "C hosts" in notes and "fmi2Discard" in notes and "fmi2Fatal" in notes
    (path,) = build.build_all(tmp_path, ["Drive"], fmi_versions=(2,))
    assert "fmi2Discard" in capsys.readouterr().err
    names = zipfile.ZipFile(path).namelist()
    assert "binaries/linux64/Drive.so" in names
    assert "binaries/linux64/Drive.pythonfmu.so" not in names
    assert validate_fmu(str(path)) == []
    # The plain binary is pythonfmu's, byte for byte.
    assert zipfile.ZipFile(path).read("binaries/linux64/Drive.so") == \
        build.pythonfmu_binary().read_bytes()

    # ... and reports pythonfmu's own statuses (the native wrapper maps both to fmi2Error).
    from fmpy import extract
    from fmpy.fmi1 import FMICallException

    from conftest import FmuInstance

    plain = FmuInstance("Drive", Path(extract(str(path), str(tmp_path / "x"))), "plain")
    try:
        plain.initialize()
        with pytest.raises(FMICallException) as refused_param:
            plain.set({"F_max": 1.0})
        plain.set({"F_ref": math.nan})
        with pytest.raises(FMICallException) as refused_step:
            plain.step(0.01)
        assert (refused_param.value.status, refused_step.value.status) == (4, 2)  # Fatal, Discard
        assert "F_ref" in plain.messages()
    finally:
        plain.free()


@pytest.mark.slow
def test_cli_build_into_a_folder(tmp_path: Path) -> None:
    """`cranefmu build --only Drive`: the FMI 2.0 and the FMI 3.0 Drive (two builds: slow)."""
    res = subprocess.run([sys.executable, "-m", "cranefmu", "build", "--out", str(tmp_path),
                          "--only", "Drive"], capture_output=True, text=True, timeout=120,
                         check=False)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "Drive.fmu").exists() and "Drive.fmu" in res.stdout
    assert validate_fmu(str(tmp_path / "Drive.fmu")) == []
    # ... and the FMI 3.0 version next to it, in fmi3/.
    fmu3 = tmp_path / "fmi3" / "Drive.fmu"
    assert str(fmu3) in res.stdout and validate_fmu(str(fmu3)) == []
    assert 'fmiVersion="3.0"' in zipfile.ZipFile(fmu3).read("modelDescription.xml").decode()


def test_every_fmu_module_in_the_checkout_is_built(fmu_paths) -> None:
    assert set(fmu_paths) == set(available_fmus()) and "Drive" in fmu_paths
    assert all(p.exists() for p in fmu_paths.values())


def test_fmu_warns_when_another_pythonfmu_serves_it(monkeypatch) -> None:
    """All pythonfmu FMUs in a process share one pythonfmu package (the first imported)."""
    import pythonfmu
    from pythonfmu.enums import Fmi2Status

    from cranefmu.runtime.fmus import fmu_class

    Drive = fmu_class("Drive")

    assert not [m for m in Drive(instance_name="ok").log_queue if m.status == Fmi2Status.warning]
    monkeypatch.setattr(pythonfmu, "__version__", "0.6.9")
    warned = [m.msg for m in Drive(instance_name="w").log_queue
              if m.status == Fmi2Status.warning]
    assert warned and "0.6.9" in warned[0] and "0.7.0" in warned[0]


def test_non_json_hidden_state_is_refused_with_a_clear_message() -> None:
    from cranefmu.runtime.errors import CraneError
    from cranefmu.runtime.fmus import fmu_class

    Drive = fmu_class("Drive")

    d = Drive(instance_name="x")
    d.exit_initialization_mode()
    d.model.get_state = lambda: {"F": object()}
    with pytest.raises(CraneError, match="not JSON-able"):
        d._get_fmu_state()


def test_variable_table_matches_the_model_description(fmu_paths) -> None:
    """The table the native wrapper checks calls against (cranefmu.build.vartable)."""
    import xml.etree.ElementTree as ET

    for name, path in fmu_paths.items():
        with zipfile.ZipFile(path) as z:
            md = ET.fromstring(z.read("modelDescription.xml"))
            lines = z.read(f"binaries/linux64/{name}.variables").decode().splitlines()
        assert lines[0] == "cranefmu-variables 1"
        assert lines[1] == f"guid {md.get('guid')}"
        rows = [ln.split() for ln in lines if ln.startswith("var ")]
        svs = list(md.iter("ScalarVariable"))
        assert len(rows) == len(svs)
        for row, sv in zip(rows, svs, strict=True):
            kind = next(e.tag for e in sv if e.tag in ("Real", "String"))[0]
            assert row[1:3] == [sv.get("valueReference"), kind], row
            assert row[3:5] == [sv.get("causality"), sv.get("variability")], row
            assert row[6] == sv.get("name")
            # FMI 2.0 defaults: parameters exact, outputs calculated, inputs none.
            assert row[5] == {"parameter": "exact", "output": "calculated",
                              "input": "-"}[sv.get("causality")], row
