"""Which variant of this package runs: compiled (Cython extension modules) or interpreted.

``cranefmu build`` may put compiled modules (``<module><EXT_SUFFIX>``) next to the sources
of the bundled package; Python imports them when their suffix is the running
interpreter's, the sources otherwise (see ``src/cranefmu/build/compile.py``). When compiled
modules exist but could not be loaded, the FMU's entry module imports the sources and
stores the reason as ``COMPILED_FALLBACK`` on the package.
"""

from __future__ import annotations

import os
import sys
from importlib.machinery import EXTENSION_SUFFIXES

#: The package this module belongs to (``cranefmu.runtime`` or the bundled name).
_PACKAGE = __name__.rpartition(".")[0]
_ROOT = os.path.dirname(os.path.abspath(__file__))


def compiled_modules() -> list[str]:
    """Names (relative to the package) of its imported modules that are extension modules."""
    prefix = _PACKAGE + "."
    return sorted(name[len(prefix):] for name, mod in list(sys.modules.items())
                  if name.startswith(prefix)
                  and str(getattr(mod, "__file__", "") or "").endswith(tuple(EXTENSION_SUFFIXES)))


def shipped_extensions() -> list[str]:
    """File names of the extension modules present in the package folder (any platform)."""
    found = []
    for folder, dirs, files in os.walk(_ROOT):
        dirs[:] = [d for d in dirs if d != "__pycache__"]
        found += [os.path.relpath(os.path.join(folder, f), _ROOT) for f in files
                  if f.endswith((".so", ".pyd"))]
    return sorted(found)


def describe() -> str:
    """One line for the FMU's log: which variant runs, and why when it is not the compiled
    one although compiled modules were bundled."""
    loaded = compiled_modules()
    if loaded:
        return (f"runtime compiled (Cython extension modules): {len(loaded)} modules "
                f"({', '.join(loaded)})")
    shipped = shipped_extensions()
    if not shipped:
        return "runtime interpreted (built without compiled modules)"
    fallback = getattr(sys.modules.get(_PACKAGE), "COMPILED_FALLBACK", None)
    if fallback:
        return f"runtime interpreted: the compiled modules could not be loaded ({fallback})"
    return (f"runtime interpreted: the bundled compiled modules ({shipped[0]}, ...) are not "
            f"for this Python (it loads {EXTENSION_SUFFIXES[0]})")
