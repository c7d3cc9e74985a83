"""Run an SSP archive in the Open Simulation Platform's libcosim (through libcosimpy).

libcosim loads the archive with its own SSP loader (components, connections, the first
parameter set of each component, DefaultExperiment) and steps it with its fixed-step
algorithm: every FMU steps from ``t_k`` to ``t_k + h`` with the inputs transferred at
``t_k``, i.e. Jacobi. On the same archive this equals the cranefmu master with
``algorithm = "jacobi"`` (see tests/test_osp.py for the measured difference).

This module is for checking interoperability; docs/using-the-fmus.md shows the plain
libcosimpy calls a user of another tool would write.
"""

from __future__ import annotations

import io
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from ..runtime.errors import CraneError
from .results import Results
from .ssp_read import read_ssp

#: libcosim counts time in integer nanoseconds.
_NS = 1_000_000_000


class OspError(CraneError, RuntimeError):
    """libcosim could not load or run an archive (names the archive, variable or time)."""


def _quiet_logging() -> None:
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    # libcosim logs every FMI call at debug level by default.
    log_output_level(CosimLogLevel.WARNING)


def _refuse_fmi3(ssp: Path, desc: Any) -> None:
    """libcosimpy 0.0.6 does not load FMI 3.0 FMUs, and trying ends the process (a segfault
    in cosim_execution_add_slave, measured): refuse such an archive before libcosim sees it."""
    fmi3 = []
    with zipfile.ZipFile(ssp) as z:
        for c in desc.components:
            with zipfile.ZipFile(io.BytesIO(z.read(c.source))) as fmu:
                version = ET.fromstring(fmu.read("modelDescription.xml")).get("fmiVersion", "")
            if version.startswith("3."):
                fmi3.append(f"{c.name} ({c.source})")
    if fmi3:
        raise OspError(f"{ssp.name}: libcosim (libcosimpy 0.0.6) does not load FMI 3.0 FMUs; "
                       f"FMI 3.0 here: {', '.join(fmi3)}. Export the scenario with FMI 2.0 "
                       "FMUs for libcosim (e.g. --fmu-dir fmus)")


def simulate_ssp_libcosim(ssp: Path | str, *, record: list[str] | None = None,
                          step: float | None = None, stop: float | None = None) -> Results:
    """Run ``ssp`` in libcosim from its DefaultExperiment start to ``stop``.

    Args:
        ssp: The ``.ssp`` archive (e.g. from :func:`cranefmu.cosim.ssp.export_ssp`).
        record: ``"inst.var"`` Real variables to record; default every Real output connector
            of the SSD.
        step: Communication step in s; default the archive's (OSP annotation).
        stop: Stop time in s; default the archive's DefaultExperiment stopTime.

    Returns:
        Results at ``start + k h`` for ``k = 1 … n`` (libcosimpy's time-series observer
        cannot return the initial sample), ``meta["tool"] = "libcosim"``.

    Raises:
        OspError: The archive does not load, has FMI 3.0 FMUs, a variable is unknown, or a
            step fails.
    """
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver

    ssp = Path(ssp).resolve()
    desc = read_ssp(ssp)
    _refuse_fmi3(ssp, desc)
    h = step if step is not None else desc.step
    t_end = stop if stop is not None else desc.stop
    if h is None or not h > 0:
        raise OspError(f"{ssp.name}: no communication step in the archive; pass step=")
    if t_end is None or not t_end > desc.start:
        raise OspError(f"{ssp.name}: stop = {t_end!r} s must be given and > start "
                       f"{desc.start!r} s")
    h_ns = int(round(h * _NS))
    n_steps = int(round((t_end - desc.start) / h))
    if record is None:
        record = [f"{c.name}.{n}" for c in desc.components
                  for n, (kind, typ, _u) in c.connectors.items()
                  if kind == "output" and typ == "Real"]

    _quiet_logging()
    try:
        ex = CosimExecution.from_ssp_file(str(ssp), step_size=h_ns)
    except AssertionError as exc:
        raise OspError(f"libcosim could not load {ssp}: {exc}") from None
    index = {info.name.decode(): info.index for info in ex.slave_infos()}
    refs: list[tuple[int, int]] = []
    for ref in record:
        inst, _, var = ref.partition(".")
        if inst not in index:
            raise OspError(f"record entry {ref!r}: libcosim has no instance {inst!r}; "
                           f"instances: {', '.join(sorted(index))}")
        found = [v for v in ex.slave_variables(index[inst]) if v.name.decode() == var]
        if not found or found[0].type != CosimVariableType.REAL.value:
            raise OspError(f"record entry {ref!r}: {inst} has no Real variable {var!r}")
        refs.append((index[inst], int(found[0].reference)))
    observer = CosimObserver.create_time_series(buffer_size=n_steps + 1)
    ex.add_observer(observer)
    for si, vr in refs:
        observer.start_time_series(si, vr, CosimVariableType.REAL)
    if not ex.simulate_until(desc.start * _NS + n_steps * h_ns):
        from libcosimpy._internal import get_last_error_message

        status = ex.status()
        raise OspError(f"libcosim stopped {ssp.name} at t = {status.current_time / _NS:.6g} s: "
                       f"{get_last_error_message()}")
    data = np.empty((n_steps, len(refs)))
    time = None
    for j, (si, vr) in enumerate(refs):
        t_ns, steps, values = observer.time_series_real_samples(si, vr, from_step=1,
                                                                sample_count=n_steps)
        if len(values) == n_steps:
            data[:, j] = values
            if time is None:
                time = np.asarray(t_ns, dtype=np.float64) / _NS
            continue
        # A component with its own step (OSP StepSizeHint, a decimation factor) is sampled
        # at its steps only (and at step 0, its initial output): hold each sample until
        # the next, on the base step grid.
        _, steps, values = observer.time_series_real_samples(si, vr, from_step=0,
                                                             sample_count=n_steps + 1)
        steps = np.asarray(steps)
        idx = np.searchsorted(steps, np.arange(1, n_steps + 1), side="right") - 1
        if len(values) == 0 or steps[0] != 0 or steps[-1] > n_steps:
            raise OspError(f"libcosim returned {len(values)} samples of {record[j]}, "
                           f"expected {n_steps} or one per step of its own")
        data[:, j] = np.asarray(values, dtype=np.float64)[idx]
    if time is None:
        time = desc.start + np.arange(1, n_steps + 1) * h
    meta: dict[str, Any] = {"tool": "libcosim", "algorithm": "fixed-step (jacobi)",
                            "step": h, "start": desc.start, "stop": t_end, "ssp": str(ssp)}
    return Results(time, record, data, meta)
