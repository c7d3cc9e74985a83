"""How the native wrapper finds Python and numpy on an importing machine that is not the
build machine (src/cranefmu/build/native/find_python.c and python_check.py).

Other machines are emulated with mount namespaces (``unshare -m``, needs root, as in CI):
folders are hidden under an empty tmpfs and library files under /dev/null, for the C host
only (tests/c_host/host.c, with an empty environment unless a test gives one).
"""

from __future__ import annotations

import glob
import os
import re
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

import test_c_host
import test_fmi3
from cranefmu.build import embedded_python
from test_c_host import run_every_fmu

# The C host and the extracted FMUs of tests/test_c_host.py (module-scoped fixtures).
host = test_c_host.host
fmus = test_c_host.fmus
# The same for the FMI 3.0 FMUs (tests/test_fmi3.py): their wrapper shares find_python.c.
host3 = test_fmi3.host3
fmus3 = test_fmi3.fmus3

BUILD_XY = "{}.{}".format(*sys.version_info[:2])
#: Where this (the build) Python and its environment keep numpy.
VENV_SITE = Path(sysconfig.get_paths()["purelib"])
BASE_SITE = Path(sysconfig.get_paths(vars={"base": sys.base_prefix,
                                           "platbase": sys.base_prefix})["purelib"])
BUILD_LIBPYTHON = Path(sysconfig.get_config_var("LIBDIR") or "/") / (
    sysconfig.get_config_var("INSTSONAME") or "-")
DEBIAN_PYTHON = Path("/usr/bin/python3")
DEBIAN_SITE = Path("/usr/lib/python3/dist-packages")
#: Shared libpythons on the library search path (what the soname steps can find).
SYSTEM_LIBPYTHONS = sorted({p for d in ("/usr/lib/x86_64-linux-gnu", "/usr/lib", "/usr/local/lib",
                                        "/lib/x86_64-linux-gnu")
                            for p in glob.glob(f"{d}/libpython3*.so*") if not os.path.islink(p)})


def _namespaces_work() -> bool:
    unshare = shutil.which("unshare")
    if unshare is None or os.geteuid() != 0:
        return False
    return subprocess.run([unshare, "-m", "true"], capture_output=True, check=False).returncode == 0


NAMESPACES = _namespaces_work()


def hidden(*paths: Path | str) -> list[str]:
    """Command prefix that runs the rest of the command line with ``paths`` hidden.

    Without mount namespaces the test is skipped, except under CI (root there), where
    that is a failure."""
    if not NAMESPACES:
        if os.environ.get("CI"):
            pytest.fail("mount namespaces (unshare -m as root) are required under CI")
        pytest.skip("needs root and unshare -m (mount namespaces); CI has both")
    mount = shutil.which("mount") or "/bin/mount"
    script = ["set -e"]
    for p in map(Path, paths):
        if p.is_dir():
            script.append(f"{mount} -t tmpfs -o size=64k cranefmu-hidden '{p}'")
        elif p.exists():
            script.append(f"{mount} --bind /dev/null '{p}'")
    script.append('exec "$@"')
    return [shutil.which("unshare") or "unshare", "-m", "/bin/sh", "-c", "; ".join(script), "sh"]


def logs(out: str) -> list[tuple[int, str, str]]:
    return [(int(s), c, m) for s, c, m in re.findall(r"^log (\d) (\S*) (.*)$", out, re.M)]


def in_venv() -> None:
    assert sys.prefix != sys.base_prefix and (VENV_SITE / "numpy").is_dir(), (
        "the tests run in the project's virtual environment with numpy (README set-up)")


# -- (a) numpy only in the project's venv -------------------------------------------------

def test_a_base_numpy_hidden_every_fmu_runs_from_the_build_environment(host, fmus) -> None:
    in_venv()
    out = run_every_fmu(host, fmus, prefix=hidden(BASE_SITE))
    for text in out.values():
        (info,) = [m for s, c, m in logs(text) if "cranefmu: using" in m]
        assert f"numpy {_numpy_version()} from {VENV_SITE} (the build environment)" in info


def _numpy_version() -> str:
    import numpy

    return numpy.__version__


@pytest.mark.parametrize("variable", ["VIRTUAL_ENV", "CRANEFMU_PYTHONPATH"])
def test_a_virtual_env_and_cranefmu_pythonpath_are_honoured(host, fmus, variable) -> None:
    in_venv()
    value = sys.prefix if variable == "VIRTUAL_ENV" else str(VENV_SITE)
    res = fmus["Drive"].run(host, "set F_ref 1000", "init 0", "step 5 0.001", "get F", "end",
                            env={variable: value}, prefix=hidden(BASE_SITE))
    assert res.returncode == 0, res.stdout + res.stderr
    assert f"from {VENV_SITE} ({variable})" in res.stdout, res.stdout
    assert fmus["Drive"].values(res.stdout)["F"][0] > 0


# -- (b) the build machine's Python hidden: Debian's python3 and python3-numpy -------------

def _debian_python() -> tuple[str, Path]:
    """X.Y and numpy folder of Debian's /usr/bin/python3 (.ci/run installs it)."""
    if sys.base_prefix == "/usr":
        pytest.skip("the build Python is the system's own: there is no other one to hide")
    res = subprocess.run([str(DEBIAN_PYTHON), "-c", "import sys, numpy; print('%d.%d' % "
                          "sys.version_info[:2]); print(numpy.__file__)"],
                         capture_output=True, text=True, check=False) \
        if DEBIAN_PYTHON.exists() else None
    if res is None or res.returncode != 0:
        msg = ("Debian's python3 with python3-numpy is missing (.ci/run installs it: "
               "apt-get install python3 python3-numpy libpython3-dev)")
        if os.environ.get("CI"):
            pytest.fail(msg)
        pytest.skip(msg)
    xy, numpy_file = res.stdout.split()
    return xy, Path(numpy_file).parent.parent


def test_b_build_python_hidden_every_fmu_runs_on_debians_python(host, fmus) -> None:
    xy, numpy_dir = _debian_python()
    out = run_every_fmu(host, fmus, prefix=hidden(sys.base_prefix, sys.prefix))
    for text in out.values():
        (info,) = [m for s, c, m in logs(text) if "cranefmu: using" in m]
        assert f"cranefmu: using Python {xy}." in info and "sys.prefix /usr)" in info, info
        assert f"from {numpy_dir} (this Python's own sys.path)" in info, info


# -- (c) clean refusals --------------------------------------------------------------------

def _refused(res: subprocess.CompletedProcess[str]) -> str:
    """The one message of a refused fmi2Instantiate (NULL, status 3, no crash)."""
    assert res.returncode == 5 and "instantiate null" in res.stdout, res.stdout + res.stderr
    (msg,) = logs(res.stdout)
    assert msg[:2] == (3, "logStatusError"), msg
    return msg[2]


@pytest.mark.parametrize("target", ["/nonexistent/lib/libpython3.11.so.1.0", "/etc/hostname"])
def test_c_cranefmu_libpython_that_cannot_load_is_named(host, fmus, target) -> None:
    res = fmus["Drive"].run(host, "init 0", "end", env={"CRANEFMU_LIBPYTHON": target})
    msg = _refused(res)
    assert f"CRANEFMU_LIBPYTHON {target}: " in msg, msg
    why = "No such file" if target.startswith("/nonexistent") else "invalid ELF header|too short"
    assert re.search(why, msg), msg
    assert "unset it" in msg


def test_c_numpy_missing_everywhere(host, fmus) -> None:
    in_venv()
    res = fmus["Drive"].run(host, "init 0", "end",
                            prefix=hidden(BASE_SITE, VENV_SITE, DEBIAN_SITE))
    msg = _refused(res)
    assert msg.startswith("cranefmu: the FMU needs numpy, which Python "
                          f"{sys.version.split()[0]} ("), msg
    assert "No module named 'numpy'" in msg
    # What was tried, and the command that installs it for the Python in use.
    assert "CRANEFMU_PYTHONPATH (not set)" in msg and "VIRTUAL_ENV (not set)" in msg
    assert f"the build environment's {VENV_SITE} (no numpy there)" in msg, msg
    assert f"Install it with `{sys.base_prefix}/bin/python{BUILD_XY} -m pip install numpy`" in msg


def test_c_no_libpython_anywhere_lists_every_step(host, fmus, tmp_path) -> None:
    """Build Python, the system's libpythons (soname and python3-on-PATH steps) hidden."""
    empty = tmp_path / "bin"
    empty.mkdir()
    res = fmus["Drive"].run(host, "init 0", "end", env={"PATH": str(empty)},
                            prefix=hidden(sys.base_prefix, *SYSTEM_LIBPYTHONS))
    msg = _refused(res)
    assert msg.startswith("cranefmu: no libpython could be loaded"), msg
    steps = ["CRANEFMU_LIBPYTHON not set; no Python in the host process",
             f"the build machine's {BUILD_LIBPYTHON}: ", "python3 on PATH: none",
             *(f"soname libpython3.{m}.so.1.0: " for m in range(14, 9, -1))]
    positions = [msg.find(s) for s in steps]
    assert -1 not in positions and positions == sorted(positions), (steps, msg)
    assert "apt-get install" in msg and "CRANEFMU_LIBPYTHON" in msg


def _other_python() -> tuple[Path, str] | None:
    """A CPython 3.10-3.14 of another X.Y than the build's, with a shared libpython."""
    for exe in sorted(glob.glob("/root/.pyenv/versions/3.1[0-4]*/bin/python3")):
        root = Path(exe).parents[1]
        xy = ".".join(root.name.split(".")[:2])
        if xy != BUILD_XY and (root / "lib" / f"libpython{xy}.so.1.0").exists():
            return Path(exe), xy
    return None


def test_c_python3_on_path_of_another_version_is_found(host, fmus) -> None:
    """The python3 on PATH is another 3.x (its libpython loads, numpy is not there, and the
    build environment's numpy is for the build's X.Y only)."""
    other = _other_python()
    if other is None:
        pytest.skip("no second CPython 3.10-3.14 with a shared libpython (pyenv) here")
    exe, xy = other
    res = fmus["Drive"].run(host, "init 0", "end", env={"PATH": str(exe.parent)},
                            prefix=hidden(sys.base_prefix, *SYSTEM_LIBPYTHONS))
    msg = _refused(res)
    assert f"the libpython of {exe} on PATH" in msg and f"which Python {xy}." in msg, msg
    assert f"the build environment's {VENV_SITE} (for Python {BUILD_XY}, this is {xy})" in msg
    assert f"`{exe.parents[1]}/bin/python{xy} -m pip install numpy`" in msg, msg


def test_a_python_already_in_the_host_process_is_used(host, fmus) -> None:
    res = fmus["Drive"].run(host, "init 0", "step 1 0.001", "end",
                            env={"LD_PRELOAD": str(BUILD_LIBPYTHON)})
    assert res.returncode == 0, res.stdout + res.stderr
    assert f"({BUILD_LIBPYTHON}, already in the host process;" in res.stdout, res.stdout


def test_c_cranefmu_libpython_comes_before_the_build_machines(host, fmus) -> None:
    other = _other_python()
    if other is None:
        pytest.skip("no second CPython 3.10-3.14 with a shared libpython (pyenv) here")
    exe, xy = other
    lib = exe.parents[1] / "lib" / f"libpython{xy}.so.1.0"
    res = fmus["Drive"].run(host, "init 0", "end", env={"CRANEFMU_LIBPYTHON": str(lib)})
    # Refused if that Python has no numpy (the build environment's is for another X.Y);
    # either way the one message names the Python used.
    (msg,) = [m for m in logs(res.stdout) if m[2].startswith("cranefmu: ")]
    assert f"Python {xy}." in msg[2] and f"({lib}, from CRANEFMU_LIBPYTHON;" in msg[2], msg
    assert res.returncode == (0 if msg[0] == 0 else 5), res.stdout + res.stderr


# -- python_check.py on its own (no namespace needed) -----------------------------------------

def _check_module():
    import importlib.util

    spec = importlib.util.spec_from_file_location("cranefmu_python_check",
                                                  embedded_python.PYTHON_CHECK)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_check_order_explicit_path_first_build_folder_last(tmp_path, monkeypatch) -> None:
    check = _check_module().check
    for d in ("explicit", f"venv/lib/python{BUILD_XY}/site-packages", "build"):
        pkg = tmp_path / d / "cranefmu_fake_dep"
        pkg.mkdir(parents=True)
        (pkg / "__init__.py").write_text(f"WHERE = {d!r}\n")
    (tmp_path / "stray" / "cranefmu_fake_dep").mkdir(parents=True)  # a namespace package
    build = str(tmp_path / "build")
    cases = [
        ({"CRANEFMU_PYTHONPATH": str(tmp_path / "explicit"), "VIRTUAL_ENV": str(tmp_path / "venv")},
         "explicit", "CRANEFMU_PYTHONPATH"),
        ({"VIRTUAL_ENV": str(tmp_path / "venv")}, f"venv/lib/python{BUILD_XY}/site-packages",
         "VIRTUAL_ENV"),
        ({}, "build", "the build environment"),
    ]
    original = list(sys.path)
    for env, where, label in cases:
        monkeypatch.setattr(sys, "path", [str(tmp_path / "stray"), *original])
        monkeypatch.delitem(sys.modules, "cranefmu_fake_dep", raising=False)
        ok, message = check(("cranefmu_fake_dep",), (build,), BUILD_XY, "test", env)
        assert ok, message
        assert sys.modules["cranefmu_fake_dep"].WHERE == where
        assert f"({label})" in message, message
    # The build folder is not used by another X.Y, and a missing module is named.
    monkeypatch.setattr(sys, "path", list(original))
    monkeypatch.delitem(sys.modules, "cranefmu_fake_dep", raising=False)
    ok, message = check(("cranefmu_fake_dep",), (build,), "2.7", "test", {})
    assert not ok
    assert f"the build environment's {build} (for Python 2.7, this is {BUILD_XY})" in message
    assert "needs cranefmu_fake_dep" in message and "pip install cranefmu_fake_dep" in message


def test_recorded_requirements_are_the_bundles_third_party_imports() -> None:
    from test_package_rules import RUNTIME_THIRD_PARTY

    # pythonfmu and pythonfmu3 travel inside the FMUs (their builders bundle them).
    bundled_by_builders = {"pythonfmu", "pythonfmu3"}
    assert set(embedded_python.RUNTIME_REQUIREMENTS) == RUNTIME_THIRD_PARTY - bundled_by_builders
    env = embedded_python.build_environment()
    assert env["paths"] == [str(VENV_SITE)] and env["version"] == BUILD_XY
    assert embedded_python.c_string('a"b\\c?\n') == '"a\\"b\\\\c\\077\\n"'


# -- the FMI 3.0 wrapper searches the same way ----------------------------------------------

def test_fmi3_base_numpy_hidden_runs_from_the_build_environment(host3, fmus3) -> None:
    in_venv()
    d = fmus3["Drive"]
    res = d.run(host3, "set F_ref 1000", "init 0", "step 5 0.001", "get F", "end",
                prefix=hidden(BASE_SITE))
    assert res.returncode == 0, res.stdout + res.stderr
    (info,) = [m for s, c, m in logs(res.stdout) if "cranefmu: using" in m]
    assert f"numpy {_numpy_version()} from {VENV_SITE} (the build environment)" in info
    assert d.values(res.stdout)["F"][0] > 0


def test_fmi3_missing_cranefmu_libpython_is_named(host3, fmus3) -> None:
    target = "/nonexistent/lib/libpython3.11.so.1.0"
    res = fmus3["Drive"].run(host3, "init 0", "end", env={"CRANEFMU_LIBPYTHON": target})
    msg = _refused(res)
    assert f"CRANEFMU_LIBPYTHON {target}: " in msg and "No such file" in msg, msg
