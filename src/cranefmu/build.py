"""Build the project's FMUs into ``fmus/`` (``cranefmu build``).

Each FMU carries a copy of this package under a build-specific name,
``cranefmu_<version>_<hash>``, where the hash covers every bundled source file. pythonfmu
FMUs run in the importing process's Python and share ``sys.modules``; with a unique name,
an FMU built from one version of cranefmu can never run another version's code, while
FMUs built from the same sources share one copy.
"""

from __future__ import annotations

import hashlib
import shutil
import sys
import tempfile
from pathlib import Path

from . import __version__

PACKAGE_DIR = Path(__file__).resolve().parent
#: model name -> module in cranefmu.fmus holding the FMU class of that name.
FMU_MODULES: dict[str, str] = {
    "CranePlant": "plant_fmu",
    "CraneController": "controller_fmu",
    "CraneTrajectory": "trajectory_fmu",
    "Drive": "drive_fmu",
}


def _bundled_files() -> list[Path]:
    return sorted(p for p in PACKAGE_DIR.rglob("*.py") if "__pycache__" not in p.parts)


def package_tag() -> str:
    """Name under which this version of the package is bundled, e.g. ``cranefmu_0_1_0_ab12cd34``."""
    h = hashlib.sha256()
    for p in _bundled_files():
        h.update(p.relative_to(PACKAGE_DIR).as_posix().encode())
        h.update(p.read_bytes())
    return f"cranefmu_{__version__.replace('.', '_')}_{h.hexdigest()[:8]}"


def available_fmus() -> list[str]:
    """Model names whose FMU class module exists in this checkout."""
    return [n for n, m in FMU_MODULES.items() if (PACKAGE_DIR / "fmus" / f"{m}.py").exists()]


def build_fmu(name: str, out_dir: Path | str) -> Path:
    """Build one FMU.

    Args:
        name: Model name, a key of :data:`FMU_MODULES`.
        out_dir: Folder that receives ``<name>.fmu``.

    Returns:
        Path of the FMU written.
    """
    from pythonfmu.builder import FmuBuilder

    if name not in FMU_MODULES:
        raise ValueError(f"unknown FMU {name!r}; known: {', '.join(FMU_MODULES)}")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    tag = package_tag()
    with tempfile.TemporaryDirectory(prefix="cranefmu_build_") as tmp:
        tmpd = Path(tmp)
        pkg = tmpd / tag
        shutil.copytree(PACKAGE_DIR, pkg, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        script = tmpd / f"{name}_{tag.split('_')[-1]}.py"
        script.write_text(
            f'"""FMU entry module: {name} from {tag}."""\n'
            "import ctypes as _ctypes\n"
            "\n"
            "# pythonfmu 0.7.0's binary executes this file once per fmi2Instantiate with this\n"
            "# module's dict as globals and then releases one reference to that dict that it\n"
            "# never owned; without this compensating reference a second instance in the\n"
            "# same process (or a later garbage collection) crashes the host.\n"
            "_ctypes.pythonapi.Py_IncRef(_ctypes.py_object(globals()))\n"
            f"from {tag}.fmus.{FMU_MODULES[name]} import {name}  # noqa: F401,E402\n"
        )
        saved_path = list(sys.path)
        try:
            fmu = FmuBuilder.build_FMU(
                script,
                dest=out_dir / f"{name}.fmu",
                project_files=[pkg],
                needsExecutionTool=False,
                canGetAndSetFMUstate=True,
                canSerializeFMUstate=True,
            )
        finally:
            sys.path[:] = saved_path
            for mod in [m for m in sys.modules if m == script.stem or m.startswith(tag)]:
                del sys.modules[mod]
    return Path(fmu)


def build_all(out_dir: Path | str, names: list[str] | None = None) -> list[Path]:
    """Build every FMU (or those in ``names``) into ``out_dir``; return their paths."""
    return [build_fmu(n, out_dir) for n in (names or available_fmus())]
