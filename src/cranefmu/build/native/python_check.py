"""Makes the FMU's third-party imports (numpy) importable in the Python a C host embeds.

Runs inside whatever interpreter ``find_python.c`` found on the importing machine, before
pythonfmu's binary is loaded: it must work on any Python 3 and use the standard library
only. ``cranefmu.build.embedded_python`` compiles this file into the native wrapper
and appends the call of :func:`check` with what the build machine recorded.

Search order for each required module (the first that makes all of them importable wins):

1. ``CRANEFMU_PYTHONPATH`` (``os.pathsep``-separated folders): always put first on
   ``sys.path``, because setting it is an explicit request.
2. The interpreter's own ``sys.path`` (its site-packages, ``PYTHONPATH``, and for a Python
   host whatever the host set up).
3. ``VIRTUAL_ENV``: that environment's ``lib/pythonX.Y/site-packages`` for this X.Y.
4. The folders the build machine imported them from (the build environment's
   site-packages), if they still exist and this is the build's Python X.Y (a compiled
   numpy works with one X.Y only).

3 and 4 are added only when something is still missing, and with :func:`site.addsitedir`
(appended, ``.pth`` files honoured), so they never shadow what the Python has itself.
"""

import importlib
import importlib.machinery
import os
import site
import sys
import sysconfig


def _regular(spec):
    """Whether ``spec`` is a real module or package, not a namespace package (an empty or
    stray folder of that name, which imports but is not the package)."""
    return spec is not None and spec.origin not in (None, "namespace")


def _missing(required, path):
    """Required modules neither imported yet nor findable on ``path``."""
    return [m for m in required
            if getattr(sys.modules.get(m), "__file__", None) is None
            and not _regular(importlib.machinery.PathFinder.find_spec(m, path))]


def _origin(name):
    """Folder holding the imported top-level module ``name``."""
    mod = sys.modules.get(name)
    f = getattr(mod, "__file__", None) or ""
    return os.path.dirname(os.path.dirname(f)) if f else "?"


def install_hint(name):
    """The command that installs ``name`` for the running Python."""
    xy = "{}.{}".format(*sys.version_info[:2])
    exe = os.path.join(sys.prefix, "bin", "python" + xy)
    if not os.path.isfile(exe):
        exe = sys.executable or "python" + xy
    stdlib = sysconfig.get_path("stdlib") or ""
    managed = os.path.isfile(os.path.join(stdlib, "EXTERNALLY-MANAGED"))
    if managed and sys.prefix == "/usr" and os.path.isfile("/usr/bin/apt-get"):
        return f"apt-get install python3-{name}"  # Debian/Ubuntu: pip is refused there
    return f"{exe} -m pip install {name}"


def check(required, build_paths, build_version, libpython, environ=None):
    """Make ``required`` importable; return ``(ok, message)``.

    Args:
        required: Top-level module names the bundle imports and does not bundle.
        build_paths: Folders the build machine imported them from.
        build_version: ``"X.Y"`` of the build machine's Python.
        libpython: Which libpython is in use and why (for the messages).
        environ: The environment (default ``os.environ``).

    Returns:
        ``(True, where each module comes from)`` or ``(False, one message naming the
        missing module, the Python in use, what was tried and the install command)``.
    """
    env = os.environ if environ is None else environ
    xy = "{}.{}".format(*sys.version_info[:2])
    tried = []
    via = {}

    def add(folder, label, source, first=False):
        """Put ``folder`` on sys.path; note what it provides in ``tried``."""
        before = set(_missing(required, sys.path))
        if first:
            if folder not in sys.path:
                sys.path.insert(0, folder)
        else:
            site.addsitedir(folder)
        gained = sorted(before - set(_missing(required, sys.path)))
        for m in gained:
            via[m] = source
        if gained:
            outcome = ", ".join(gained) + " found"
        else:
            outcome = ("no " + ", ".join(sorted(before)) + " there") if before else "added"
        tried.append(f"{label} {folder} ({outcome})")

    explicit = env.get("CRANEFMU_PYTHONPATH", "")
    for folder in reversed([p for p in explicit.split(os.pathsep) if p]):
        if os.path.isdir(folder):
            add(folder, "CRANEFMU_PYTHONPATH", "CRANEFMU_PYTHONPATH", first=True)
        else:
            tried.append(f"CRANEFMU_PYTHONPATH entry {folder} (does not exist)")
    if not explicit:
        tried.append("CRANEFMU_PYTHONPATH (not set)")
    own = "this Python's own sys.path"
    tried.append(own)

    venv = env.get("VIRTUAL_ENV", "")
    if not venv:
        tried.append("VIRTUAL_ENV (not set)")
    elif _missing(required, sys.path):
        folder = os.path.join(venv, "lib", "python" + xy, "site-packages")
        if os.path.isdir(folder):
            add(folder, "VIRTUAL_ENV", "VIRTUAL_ENV")
        else:
            tried.append(f"VIRTUAL_ENV {folder} (does not exist)")

    for folder in build_paths:
        if not _missing(required, sys.path):
            break
        if build_version != xy:
            tried.append(f"the build environment's {folder} (for Python {build_version}, "
                         f"this is {xy})")
        elif not os.path.isdir(folder):
            tried.append(f"the build environment's {folder} (no longer exists)")
        else:
            add(folder, "the build environment's", "the build environment")

    python = f"Python {sys.version.split()[0]} ({libpython}; sys.prefix {sys.prefix})"
    found = []
    for name in required:
        try:
            if name in _missing([name], sys.path):
                raise ModuleNotFoundError(f"No module named {name!r}")
            importlib.import_module(name)
        except Exception as exc:  # ImportError, or a build for another Python
            return False, (
                f"cranefmu: the FMU needs {name}, which {python} cannot import "
                f"({type(exc).__name__}: {exc}). Looked in: {'; '.join(tried)}. Install it "
                f"with `{install_hint(name)}`, or set CRANEFMU_PYTHONPATH to a folder holding "
                f"{name} for Python {xy}, or CRANEFMU_LIBPYTHON to the libpython of a Python "
                "that has it.")
        version = getattr(sys.modules[name], "__version__", "")
        found.append(f"{name} {version} from {_origin(name)} ({via.get(name, own)})")
    return True, f"{python}; {', '.join(found)}"
