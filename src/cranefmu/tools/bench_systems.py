"""What ``cranefmu bench`` (:mod:`cranefmu.tools.bench`) runs and inspects.

The master system of a scenario config recording a few columns, the same system over
trivial pythonfmu stand-ins with the same variables (the floor: pythonfmu + fmpy + master
alone), whether an FMU ships the compiled runtime, and the memory an instance adds.
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from ..build.bundle import ENTRY_PRELUDE
from ..cosim.master import System, read_model_description


def ships_compiled(fmu: Path | str) -> bool:
    """Whether the FMU file ships the compiled runtime (extension modules of the bundle)."""
    import zipfile

    with zipfile.ZipFile(fmu) as z:
        return any(n.startswith("resources/cranefmu_") and n.endswith((".so", ".pyd"))
                   for n in z.namelist())


#: Signals recorded in the benchmark runs (all tools record the same, few columns).
BENCH_RECORD = ("x_load", "y_load", "z_load", "x_ref", "y_ref", "z_ref")


def load_system(config: Path, step: float | None = None, stop: float | None = None,
                fmu_dir: Path | None = None) -> System:
    """The master :class:`~cranefmu.cosim.master.System` of a scenario config, with optional step
    (s), stop time (s) and FMU folder (``fmu_dir`` of :func:`cranefmu.cosim.config.load_config`),
    recording only :data:`BENCH_RECORD` (where present)."""
    from ..cosim.config import load_config

    system = load_config(config, fmu_dir=fmu_dir).system
    changes: dict[str, Any] = {}
    if step is not None:
        changes["step"] = step
    if stop is not None:
        h = step or system.step
        changes["stop"] = system.start + round((stop - system.start) / h) * h
    record = [f"{f.name}.{v.name}" for f in system.fmus
              for v in read_model_description(f.path).modelVariables
              if v.causality == "output" and v.name in BENCH_RECORD]
    if record:
        changes["record"] = record
    return replace(system, **changes)


_TRIVIAL_TEMPLATE = '''"""Trivial stand-in for {model}: same variables, no work (bench floor)."""
''' + ENTRY_PRELUDE + '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real, String  # noqa: E402
from pythonfmu.enums import Fmi2Initial  # noqa: E402

PARAMS = {params!r}
STRINGS = {strings!r}
INPUTS = {inputs!r}
OUTPUTS = {outputs!r}


class {cls}(Fmi2Slave):
    """Declares {model}'s variables; do_step does nothing."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for n, v in PARAMS.items():
            setattr(self, n, v)
            self.register_variable(Real(n, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable), nested=False)
        for n, v in STRINGS.items():
            setattr(self, n, v)
            self.register_variable(String(n, causality=Fmi2Causality.parameter,
                                          variability=Fmi2Variability.fixed), nested=False)
        for n in INPUTS:
            setattr(self, n, 0.0)
            self.register_variable(Real(n, causality=Fmi2Causality.input,
                                        variability=Fmi2Variability.continuous), nested=False)
        for n in OUTPUTS:
            setattr(self, n, 0.0)
            self.register_variable(Real(n, causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous,
                                        initial=Fmi2Initial.exact), nested=False)

    def do_step(self, current_time, step_size):
        return True
'''


def trivial_system(system: System, out_dir: Path) -> System:
    """``system`` with every FMU replaced by a trivial pythonfmu FMU of the same variables.

    Args:
        system: A master System.
        out_dir: Folder for the generated sources and FMUs.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    built: dict[str, Path] = {}
    fmus = []
    for f in system.fmus:
        key = str(Path(f.path).resolve())
        if key not in built:
            md = read_model_description(key)
            model = md.coSimulation.modelIdentifier
            cls = f"Trivial{model}"
            real = [v for v in md.modelVariables if v.type == "Real"]
            src = _TRIVIAL_TEMPLATE.format(
                model=model, cls=cls,
                params={v.name: float(v.start or 0.0) for v in real
                        if v.causality == "parameter"},
                strings={v.name: str(v.start or "") for v in md.modelVariables
                         if v.type == "String" and v.causality == "parameter"},
                inputs=[v.name for v in real if v.causality == "input"],
                outputs=[v.name for v in real if v.causality == "output"])
            script = out_dir / f"{cls}.py"
            script.write_text(src)
            # A separate process: after an FMU ran here, "pythonfmu" in sys.modules may be an
            # FMU's bundled copy, which lacks the builder's binaries.
            dest = out_dir / f"{cls}.fmu"
            subprocess.run(
                [sys.executable, "-c",
                 "import sys; from pythonfmu.builder import FmuBuilder; "
                 "FmuBuilder.build_FMU(sys.argv[1], dest=sys.argv[2])", str(script), str(dest)],
                check=True, capture_output=True, cwd=out_dir)
            built[key] = dest
        fmus.append(replace(f, path=built[key]))
    return replace(system, fmus=fmus)


_RSS_CODE = """
import json, sys
from cranefmu.cosim.slave import extracted_folder
from cranefmu.cosim.checks import read_model_description
from cranefmu.cosim.system import FmuSpec
from cranefmu.cosim.slave import Slave

def rss():
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0

out = {}
for path in sys.argv[1:]:
    md = read_model_description(path)
    folder = extracted_folder(path)
    before = rss()
    sizes = []
    for k in range(2):
        s = Slave(FmuSpec(f"{md.modelName}_{k}", path), md, folder)
        s.instantiate(0.0, 1.0)
        s.enter_init()
        s.exit_init()
        sizes.append(rss())
    out[md.modelName] = [sizes[0] - before, sizes[1] - sizes[0]]
print(json.dumps(out))
"""


def instance_rss(paths: Sequence[Path]) -> dict[str, tuple[float, float]]:
    """Resident set size [MiB] an FMU instance adds, measured in a fresh process: model
    name -> ``(first instance, incl. its library and imports; a second instance)``, each
    instantiated and initialised. The
    FMUs are loaded in the order given (a later FMU of the same build shares the bundle's
    modules already imported)."""
    import json

    res = subprocess.run([sys.executable, "-c", _RSS_CODE, *map(str, paths)], check=True,
                         capture_output=True, text=True)
    return {k: (v[0], v[1]) for k, v in json.loads(res.stdout.strip().splitlines()[-1]).items()}
