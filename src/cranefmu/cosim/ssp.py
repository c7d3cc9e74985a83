"""SSP 1.0 export of a co-simulation system (``cranefmu export-ssp``); the format's shared
names (namespaces, annotations, value texts). Reading archives: :mod:`.ssp_read`.

An SSP archive (System Structure and Parameterization, Modelica Association, version 1.0)
is a zip file holding::

    SystemStructure.ssd        the system: components, connectors, connections, units,
                               DefaultExperiment
    resources/<Model>.fmu      every FMU used (one copy per distinct FMU file)
    resources/<instance>.ssv   the parameter values of one component (ParameterSet)

What :func:`export_ssp` writes for a master :class:`~cranefmu.cosim.master.System`:

* one ``ssd:Component`` per FMU instance, ``source="resources/<Model>.fmu"``;
* connectors: every output, every *connected* input and every parameter of the FMU, each
  with its type (``ssc:Real`` with the FMU's unit, ``ssc:Integer``, ``ssc:Boolean``,
  ``ssc:String``). Unconnected inputs are left out on purpose: fmpy 0.3.32's SSP reader
  pairs every input connector with a connection and silently reuses the previous
  connection's source for an input that has none (see docs/using-the-fmus.md);
* every connection the master resolves (automatic name-to-name ones and explicit ones,
  :func:`cranefmu.cosim.master.resolve_connections`), so a tool without name matching gets the
  same wiring;
* the instance's configured parameter values as ``resources/<instance>.ssv`` bound with an
  ``ssd:ParameterBinding``;
* an instance's own communication step (``FmuSpec.step``, multi-rate) as the Open
  Simulation Platform component annotation ``osp:StepSizeHint``: libcosim's fixed-step
  algorithm turns it into a step decimation factor of the base step (the component steps
  every n base steps with step n h; its inputs are set and its outputs published at its
  own steps). SSP 1.0 itself has no per-component step;
* ``ssd:DefaultExperiment`` with start and stop time and the communication step as the
  Open Simulation Platform annotation (``osp:FixedStepAlgorithm baseStepSize``), which
  libcosim reads, plus a ``org.cranefmu.master`` annotation with the master settings
  (algorithm, order, recorded variables, decimation) that ``load_ssp`` restores.

:func:`cranefmu.cosim.ssp_read.load_ssp` reads such an archive back into a
:class:`~cranefmu.cosim.master.System` (``cranefmu run model.ssp``).
"""

from __future__ import annotations

import hashlib
import math
import zipfile
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

from .. import __version__
from ..runtime.errors import CraneError
from .checks import check_system
from .scenario import MetricSettings
from .system import FmuSpec, System

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    "cf": "https://cranefmu.invalid/SSP/MasterSettings",
}
for _prefix, _uri in NS.items():
    ET.register_namespace(_prefix, _uri)

#: Annotation types this module writes and reads.
OSP_ANNOTATION = "com.opensimulationplatform"
MASTER_ANNOTATION = "org.cranefmu.master"
SSD_NAME = "SystemStructure.ssd"
#: FMI types that can travel through a connection (the master's exchange types).
_CONNECTOR_TYPES = ("Real", "Integer", "Boolean", "String")
#: Fixed time stamp of every archive member, so the same system gives the same archive.
_ZIP_DATE = (2020, 1, 1, 0, 0, 0)


class SspError(CraneError, ValueError):
    """An SSP archive cannot be written or read (names the file, element and value)."""


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _real_text(value: float) -> str:
    """A float as XML text that parses back to the same float (``repr`` round-trips)."""
    v = float(value)
    if not math.isfinite(v):
        raise SspError(f"value {value!r} is not a finite number; SSP needs finite reals")
    return repr(v)


def _value_text(fmi_type: str, value: Any, where: str) -> str:
    if fmi_type == "Real":
        return _real_text(value)
    if fmi_type in ("Integer", "Enumeration"):
        if isinstance(value, bool) or int(value) != value:
            raise SspError(f"{where} = {value!r} must be an integer")
        return str(int(value))
    if fmi_type == "Boolean":
        if not isinstance(value, bool):
            raise SspError(f"{where} = {value!r} must be true or false")
        return "true" if value else "false"
    if fmi_type == "String":
        return str(value)
    raise SspError(f"{where} has FMI type {fmi_type}, which SSP parameter sets cannot hold")


def _parse_value(fmi_type: str, text: str, where: str) -> float | int | bool | str:
    try:
        if fmi_type == "Real":
            return float(text)
        if fmi_type in ("Integer", "Enumeration"):
            return int(text)
        if fmi_type == "Boolean":
            if text not in ("true", "false", "1", "0"):
                raise ValueError(text)
            return text in ("true", "1")
    except ValueError:
        raise SspError(f"{where} = {text!r} is not a valid {fmi_type}") from None
    return text


def _unit_of(var: Any) -> str | None:
    unit = getattr(var, "unit", None)
    if unit is None and getattr(var, "declaredType", None) is not None:
        unit = getattr(var.declaredType, "unit", None)
    return unit or None


# -- export ---------------------------------------------------------------------------------


def _fmu_sources(system: System) -> dict[str, str]:
    """Instance name -> archive path of its FMU; one copy per distinct file content."""
    by_digest: dict[str, str] = {}
    used: set[str] = set()
    out: dict[str, str] = {}
    for spec in system.fmus:
        p = Path(spec.path)
        digest = hashlib.sha256(p.read_bytes()).hexdigest()
        if digest not in by_digest:
            stem, n = p.stem, 1
            arc = f"resources/{stem}.fmu"
            while arc in used:
                n += 1
                arc = f"resources/{stem}_{n}.fmu"
            used.add(arc)
            by_digest[digest] = arc
        out[spec.name] = by_digest[digest]
    return out


def _unit_element(parent: ET.Element, name: str, definition: Any) -> None:
    unit = ET.SubElement(parent, _q("ssc", "Unit"), name=name)
    attrs: dict[str, str] = {}
    base = getattr(definition, "baseUnit", None) if definition is not None else None
    if base is not None:
        for key in ("kg", "m", "s", "A", "K", "mol", "cd", "rad"):
            exp = int(getattr(base, key, 0) or 0)
            if exp:
                attrs[key] = str(exp)
        factor = float(getattr(base, "factor", 1.0) or 1.0)
        offset = float(getattr(base, "offset", 0.0) or 0.0)
        if factor != 1.0:
            attrs["factor"] = _real_text(factor)
        if offset != 0.0:
            attrs["offset"] = _real_text(offset)
    ET.SubElement(unit, _q("ssc", "BaseUnit"), attrs)


def _connector(parent: ET.Element, var: Any, kind: str, units: set[str],
               unit_defs: dict[str, Any]) -> None:
    con = ET.SubElement(parent, _q("ssd", "Connector"), name=var.name, kind=kind)
    if var.type == "Real":
        unit = _unit_of(var)
        # SSP requires every referenced unit to be defined with its SI base units; a unit
        # the FMU does not define is left out rather than guessed.
        attrs = {"unit": unit} if unit in unit_defs else {}
        if attrs:
            units.add(unit)
        ET.SubElement(con, _q("ssc", "Real"), attrs)
    else:
        ET.SubElement(con, _q("ssc", var.type))
    if var.description:
        con.set("description", var.description)


def _parameter_set(name: str, spec: FmuSpec, variables: dict[str, Any]) -> bytes:
    root = ET.Element(_q("ssv", "ParameterSet"), version="1.0", name=name)
    params = ET.SubElement(root, _q("ssv", "Parameters"))
    for pname, value in spec.parameters.items():
        var = variables[pname]
        if var.type == "Enumeration":
            raise SspError(f"{spec.name}.{pname} is an Enumeration; SSP parameter sets give "
                           "enumerations by item name, which cranefmu does not write")
        p = ET.SubElement(params, _q("ssv", "Parameter"), name=pname)
        ET.SubElement(p, _q("ssv", var.type),
                      value=_value_text(var.type, value, f"{spec.name}.{pname}"))
    ET.indent(root)
    return ET.tostring(root, encoding="utf-8", xml_declaration=True)


def build_ssd(system: System, *, name: str = "crane", sources: dict[str, str] | None = None,
              metrics: MetricSettings | None = None) -> tuple[bytes, dict[str, bytes]]:
    """The SystemStructure.ssd and the .ssv parameter sets of ``system``.

    Args:
        system: A :class:`cranefmu.cosim.master.System` (checked with ``check_system``).
        name: Name of the SSD and of its system.
        sources: Instance -> archive path of its FMU (default: ``resources/<stem>.fmu``).
        metrics: A :class:`cranefmu.cosim.config.MetricSettings` (settle time in s, limits) to
            keep in the cranefmu annotation, or None.

    Returns:
        ``(ssd_xml, {archive_path: ssv_xml})``.

    Raises:
        SystemDefinitionError: The system is inconsistent (from the master's checks).
        SspError: A value cannot be written to SSP.
    """
    chk = check_system(system)
    mds = chk.mds
    conns = chk.connections
    sources = sources or {s.name: f"resources/{Path(s.path).stem}.fmu" for s in system.fmus}
    connected_inputs = {(c.dst_inst, c.dst_var) for c in conns}

    root = ET.Element(_q("ssd", "SystemStructureDescription"), version="1.0", name=name,
                      generationTool=f"cranefmu {__version__}")
    sysel = ET.SubElement(root, _q("ssd", "System"), name=name,
                          description="crane co-simulation exported by cranefmu")
    elements = ET.SubElement(sysel, _q("ssd", "Elements"))
    units: set[str] = set()
    unit_defs: dict[str, Any] = {}
    ssv_files: dict[str, bytes] = {}
    for spec in system.fmus:
        md = mds[spec.name]
        for u in getattr(md, "unitDefinitions", None) or []:
            unit_defs.setdefault(u.name, u)
        variables = {v.name: v for v in md.modelVariables}
        comp = ET.SubElement(elements, _q("ssd", "Component"), name=spec.name,
                             type="application/x-fmu-sharedlibrary", source=sources[spec.name])
        cons = ET.SubElement(comp, _q("ssd", "Connectors"))
        for kind in ("input", "output", "parameter"):
            for v in md.modelVariables:
                if v.causality != kind or v.type not in _CONNECTOR_TYPES:
                    continue
                if kind == "input" and (spec.name, v.name) not in connected_inputs:
                    continue
                _connector(cons, v, kind, units, unit_defs)
        if spec.parameters:
            ssv_path = f"resources/{spec.name}.ssv"
            ssv_files[ssv_path] = _parameter_set(spec.name, spec, variables)
            bindings = ET.SubElement(comp, _q("ssd", "ParameterBindings"))
            ET.SubElement(bindings, _q("ssd", "ParameterBinding"),
                          type="application/x-ssp-parameter-set", source=ssv_path)
        if spec.step is not None:
            canns = ET.SubElement(comp, _q("ssd", "Annotations"))
            cann = ET.SubElement(canns, _q("ssc", "Annotation"), type=OSP_ANNOTATION)
            ET.SubElement(cann, _q("osp", "StepSizeHint"), value=_real_text(spec.step))
    if conns:
        cel = ET.SubElement(sysel, _q("ssd", "Connections"))
        for c in conns:
            ET.SubElement(cel, _q("ssd", "Connection"), startElement=c.src_inst,
                          startConnector=c.src_var, endElement=c.dst_inst,
                          endConnector=c.dst_var)
    if units:
        uel = ET.SubElement(root, _q("ssd", "Units"))
        for u in sorted(units):
            _unit_element(uel, u, unit_defs.get(u))
    exp = ET.SubElement(root, _q("ssd", "DefaultExperiment"),
                        startTime=_real_text(system.start), stopTime=_real_text(system.stop))
    anns = ET.SubElement(exp, _q("ssd", "Annotations"))
    osp = ET.SubElement(anns, _q("ssc", "Annotation"), type=OSP_ANNOTATION)
    alg = ET.SubElement(osp, _q("osp", "Algorithm"))
    ET.SubElement(alg, _q("osp", "FixedStepAlgorithm"), baseStepSize=_real_text(system.step))
    master = ET.SubElement(anns, _q("ssc", "Annotation"), type=MASTER_ANNOTATION)
    settings = {"algorithm": system.algorithm, "step": _real_text(system.step),
                "decimation": str(int(system.decimation)),
                "init_passes": str(int(getattr(system, "init_passes", 3)))}
    if system.order is not None:
        settings["order"] = " ".join(system.order)
    if system.record is not None:
        settings["record"] = " ".join(system.record)
    if system.step_timeout is not None:
        settings["step_timeout"] = _real_text(system.step_timeout)
    master_el = ET.SubElement(master, _q("cf", "Master"), settings)
    if metrics is not None:
        # Inside cf:Master: an ssc:Annotation holds a single element.
        mel = ET.SubElement(master_el, _q("cf", "Metrics"),
                            settle_time=_real_text(metrics.settle_time))
        for lname, value in sorted(metrics.limits.items()):
            ET.SubElement(mel, _q("cf", "Limit"), name=lname, value=_real_text(value))
    ET.indent(root)
    return ET.tostring(root, encoding="utf-8", xml_declaration=True), ssv_files


def export_ssp(system: System, out: Path | str, *, name: str = "crane",
               metrics: MetricSettings | None = None) -> Path:
    """Write ``system`` as an SSP 1.0 archive.

    Args:
        system: A :class:`cranefmu.cosim.master.System`.
        out: Path of the ``.ssp`` file to write (its folder is created).
        name: Name of the SSD and its system.
        metrics: Metric settings to keep in the archive (see :func:`build_ssd`).

    Returns:
        ``out`` as a Path.

    Raises:
        SystemDefinitionError: The system is inconsistent (nothing is written).
        SspError: A value cannot be represented in SSP.
    """
    out = Path(out)
    sources = _fmu_sources(system)
    ssd, ssv_files = build_ssd(system, name=name, sources=sources, metrics=metrics)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".part")
    with zipfile.ZipFile(tmp, "w") as zf:
        def add(arcname: str, data: bytes, compress: int) -> None:
            info = zipfile.ZipInfo(arcname, date_time=_ZIP_DATE)
            info.compress_type = compress
            info.external_attr = 0o644 << 16
            zf.writestr(info, data)

        add(SSD_NAME, ssd, zipfile.ZIP_DEFLATED)
        for arc, data in sorted(ssv_files.items()):
            add(arc, data, zipfile.ZIP_DEFLATED)
        written: set[str] = set()
        for spec in system.fmus:
            arc = sources[spec.name]
            if arc not in written:
                written.add(arc)
                # An FMU is already a zip archive: storing it again compresses nothing.
                add(arc, Path(spec.path).read_bytes(), zipfile.ZIP_STORED)
    tmp.replace(out)
    return out
