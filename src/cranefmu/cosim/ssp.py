"""SSP 1.0 export and import of a co-simulation system (``cranefmu export-ssp``).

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
* ``ssd:DefaultExperiment`` with start and stop time and the communication step as the
  Open Simulation Platform annotation (``osp:FixedStepAlgorithm baseStepSize``), which
  libcosim reads, plus a ``org.cranefmu.master`` annotation with the master settings
  (algorithm, order, recorded variables, decimation) that :func:`load_ssp` restores.

:func:`load_ssp` reads such an archive back into a :class:`~cranefmu.cosim.master.System`
(``cranefmu run model.ssp``); it reads archives from other tools too, as long as they are
flat (no nested systems) and use FMU components.
"""

from __future__ import annotations

import hashlib
import math
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

from .. import __version__
from ..runtime.errors import CraneError
from .checks import check_system
from .scenario import MetricSettings, Scenario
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


# -- import ---------------------------------------------------------------------------------


@dataclass
class SspComponent:
    """One FMU component of an SSD.

    Attributes:
        name: Instance name.
        source: Archive path of its FMU.
        connectors: Connector name -> (kind, FMI type, unit or None).
        parameters: Values from its parameter bindings, typed by the ssv element.
    """

    name: str
    source: str
    connectors: dict[str, tuple[str, str, str | None]] = field(default_factory=dict)
    parameters: dict[str, float | int | bool | str] = field(default_factory=dict)


@dataclass
class SspDescription:
    """What :func:`read_ssp` found in an archive (flat systems only).

    Attributes:
        name: SSD name.
        components: In document order.
        connections: ``("inst.var", "inst.var")`` output -> input pairs.
        start: DefaultExperiment startTime in s (0 when absent).
        stop: DefaultExperiment stopTime in s, or None.
        step: Communication step in s from the OSP or cranefmu annotation, or None.
        master: Settings of the ``org.cranefmu.master`` annotation (strings), if any.
        settle_time: Metric settle time in s from that annotation, or None.
        limits: Metric acceptance limits from that annotation.
        units: Unit name -> base-unit exponents and factor/offset (strings).
    """

    name: str
    components: list[SspComponent]
    connections: list[tuple[str, str]]
    start: float = 0.0
    stop: float | None = None
    step: float | None = None
    master: dict[str, str] = field(default_factory=dict)
    settle_time: float | None = None
    limits: dict[str, float] = field(default_factory=dict)
    units: dict[str, dict[str, str]] = field(default_factory=dict)


def _read_parameter_set(data: bytes, where: str) -> dict[str, float | int | bool | str]:
    try:
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        raise SspError(f"{where}: not well-formed XML: {exc}") from None
    if root.tag != _q("ssv", "ParameterSet"):
        raise SspError(f"{where}: root element {root.tag!r} is not ssv:ParameterSet")
    return _parameters_of(root, where)


def _parameters_of(pset: ET.Element, where: str) -> dict[str, float | int | bool | str]:
    out: dict[str, float | int | bool | str] = {}
    for p in pset.findall("ssv:Parameters/ssv:Parameter", NS):
        pname = p.get("name", "")
        for typ in ("Real", "Integer", "Boolean", "String", "Enumeration"):
            el = p.find(f"ssv:{typ}", NS)
            if el is not None:
                if typ == "Enumeration":
                    raise SspError(f"{where}: parameter {pname!r} is an Enumeration given by "
                                   "name; only Real/Integer/Boolean/String are supported")
                out[pname] = _parse_value(typ, el.get("value", ""), f"{where}: {pname}")
                break
        else:
            raise SspError(f"{where}: parameter {pname!r} has no Real/Integer/Boolean/String "
                           "value")
    return out


def read_ssp(path: Path | str) -> SspDescription:
    """Parse the SystemStructure.ssd of an SSP archive (and its parameter sets).

    Args:
        path: The ``.ssp`` file.

    Raises:
        SspError: Missing file or member, malformed XML, nested systems, non-FMU components,
            or connections to unknown components.
    """
    path = Path(path)
    if not path.is_file():
        raise SspError(f"SSP file {str(path)!r} does not exist")
    try:
        zf = zipfile.ZipFile(path)
    except zipfile.BadZipFile:
        raise SspError(f"{str(path)!r} is not an SSP archive (not a zip file)") from None
    with zf:
        names = set(zf.namelist())
        if SSD_NAME not in names:
            raise SspError(f"{str(path)!r} has no {SSD_NAME}")
        try:
            root = ET.fromstring(zf.read(SSD_NAME))
        except ET.ParseError as exc:
            raise SspError(f"{path.name}/{SSD_NAME}: not well-formed XML: {exc}") from None
        if root.tag != _q("ssd", "SystemStructureDescription"):
            raise SspError(f"{path.name}/{SSD_NAME}: root element {root.tag!r} is not "
                           "ssd:SystemStructureDescription (SSP 1.0)")
        system = root.find("ssd:System", NS)
        if system is None:
            raise SspError(f"{path.name}/{SSD_NAME}: no ssd:System")
        desc = SspDescription(name=root.get("name", ""), components=[], connections=[])
        elements = system.find("ssd:Elements", NS)
        for el in list(elements) if elements is not None else []:
            if el.tag == _q("ssd", "System"):
                raise SspError(f"{path.name}: nested system {el.get('name')!r}; only flat "
                               "systems of FMU components are supported")
            if el.tag != _q("ssd", "Component"):
                continue
            typ = el.get("type", "application/x-fmu-sharedlibrary")
            cname = el.get("name", "")
            if typ != "application/x-fmu-sharedlibrary":
                raise SspError(f"{path.name}: component {cname!r} has type {typ!r}; only "
                               "FMUs (application/x-fmu-sharedlibrary) are supported")
            comp = SspComponent(name=cname, source=el.get("source", ""))
            if comp.source not in names:
                raise SspError(f"{path.name}: component {cname!r} refers to "
                               f"{comp.source!r}, which is not in the archive")
            for con in el.findall("ssd:Connectors/ssd:Connector", NS):
                ctype, unit = "", None
                for t in _CONNECTOR_TYPES:
                    te = con.find(f"ssc:{t}", NS)
                    if te is not None:
                        ctype, unit = t, te.get("unit")
                        break
                comp.connectors[con.get("name", "")] = (con.get("kind", ""), ctype, unit)
            for b in el.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
                where = f"{path.name}: component {cname!r} parameter binding"
                if b.get("prefix"):
                    raise SspError(f"{where}: prefix {b.get('prefix')!r} is not supported")
                if b.find("ssd:ParameterMapping", NS) is not None:
                    raise SspError(f"{where}: parameter mappings are not supported")
                src = b.get("source")
                if src is not None:
                    if src not in names:
                        raise SspError(f"{where}: {src!r} is not in the archive")
                    comp.parameters.update(_read_parameter_set(zf.read(src), f"{path.name}/{src}"))
                for pset in b.findall("ssd:ParameterValues/ssv:ParameterSet", NS):
                    comp.parameters.update(_parameters_of(pset, where))
            desc.components.append(comp)
    known = {c.name: c for c in desc.components}
    for con in system.findall("ssd:Connections/ssd:Connection", NS):
        a, b = con.get("startElement"), con.get("endElement")
        ref = (f"{a}.{con.get('startConnector')} -> {b}.{con.get('endConnector')}")
        if a not in known or b not in known:
            raise SspError(f"{path.name}: connection {ref} joins a system connector or an "
                           "unknown component; only component-to-component connections are "
                           "supported")
        if con.find("ssc:LinearTransformation", NS) is not None or \
                con.find("ssd:LinearTransformation", NS) is not None:
            raise SspError(f"{path.name}: connection {ref} has a transformation, which "
                           "the cranefmu master does not apply")
        desc.connections.append((f"{a}.{con.get('startConnector')}",
                                 f"{b}.{con.get('endConnector')}"))
    for unit in root.findall("ssd:Units/ssc:Unit", NS):
        base = unit.find("ssc:BaseUnit", NS)
        desc.units[unit.get("name", "")] = dict(base.attrib) if base is not None else {}
    exp = root.find("ssd:DefaultExperiment", NS)
    if exp is not None:
        desc.start = float(exp.get("startTime", "0"))
        if exp.get("stopTime") is not None:
            desc.stop = float(exp.get("stopTime", ""))
        for ann in exp.findall("ssd:Annotations/ssc:Annotation", NS):
            if ann.get("type") == OSP_ANNOTATION:
                fixed = ann.find("osp:Algorithm/osp:FixedStepAlgorithm", NS)
                if fixed is not None and fixed.get("baseStepSize"):
                    desc.step = float(fixed.get("baseStepSize", ""))
            elif ann.get("type") == MASTER_ANNOTATION:
                m = ann.find("cf:Master", NS)
                if m is not None:
                    desc.master = dict(m.attrib)
                met = m.find("cf:Metrics", NS) if m is not None else None
                if met is not None:
                    desc.settle_time = float(met.get("settle_time", "nan"))
                    desc.limits = {lim.get("name", ""): float(lim.get("value", "nan"))
                                   for lim in met.findall("cf:Limit", NS)}
    if desc.step is None and "step" in desc.master:
        desc.step = float(desc.master["step"])
    return desc


def extract_fmus(path: Path | str, dest: Path | str | None = None) -> dict[str, Path]:
    """Extract the FMUs of an SSP archive; return archive path -> extracted file.

    Args:
        path: The ``.ssp`` file.
        dest: Target folder; default a cache folder under the system's temp dir named after
            the archive's sha256 (so running the same archive twice extracts once).
    """
    path = Path(path)
    data = path.read_bytes()
    if dest is None:
        dest = Path(tempfile.gettempdir()) / "cranefmu_ssp" / hashlib.sha256(data).hexdigest()[:16]
    dest = Path(dest)
    out: dict[str, Path] = {}
    with zipfile.ZipFile(path) as zf:
        for member in zf.namelist():
            if not member.lower().endswith(".fmu"):
                continue
            target = (dest / member).resolve()
            if not target.is_relative_to(dest.resolve()):
                raise SspError(f"{path.name}: member {member!r} points outside the archive")
            if not target.is_file() or target.stat().st_size != zf.getinfo(member).file_size:
                target.parent.mkdir(parents=True, exist_ok=True)
                part = target.with_name(target.name + ".part")
                part.write_bytes(zf.read(member))
                part.replace(target)
            out[member] = target
    return out


def load_ssp(path: Path | str, *, extract_to: Path | str | None = None) -> System:
    """An SSP archive as a master :class:`~cranefmu.cosim.master.System`.

    The connections are the SSD's (``auto_connect`` off: an exported archive lists every
    resolved connection). Step, start and stop come from the DefaultExperiment and its OSP
    annotation; algorithm, order, recorded variables and decimation from the cranefmu
    annotation when present (defaults of :class:`~cranefmu.cosim.master.System` otherwise).

    Args:
        path: The ``.ssp`` file.
        extract_to: Folder for the FMUs (see :func:`extract_fmus`).

    Raises:
        SspError: The archive cannot be read or lacks a stop time.
    """
    desc = read_ssp(path)
    fmus = extract_fmus(path, extract_to)
    if desc.stop is None:
        raise SspError(f"{Path(path).name}: DefaultExperiment has no stopTime; give one in the "
                       "archive or run it with an explicit stop time")
    m = desc.master
    kwargs: dict[str, Any] = {
        "fmus": [FmuSpec(c.name, fmus[c.source], dict(c.parameters)) for c in desc.components],
        "connections": list(desc.connections),
        "auto_connect": False,
        "start": desc.start,
        "stop": desc.stop,
    }
    if desc.step is not None:
        kwargs["step"] = desc.step
    if "algorithm" in m:
        kwargs["algorithm"] = m["algorithm"]
    if "order" in m:
        kwargs["order"] = m["order"].split()
    if "record" in m:
        kwargs["record"] = m["record"].split()
    if "decimation" in m:
        kwargs["decimation"] = int(m["decimation"])
    if "init_passes" in m:
        kwargs["init_passes"] = int(m["init_passes"])
    if "step_timeout" in m:
        kwargs["step_timeout"] = float(m["step_timeout"])
    return System(**kwargs)


def load_ssp_scenario(path: Path | str, *, extract_to: Path | str | None = None
                      ) -> Scenario:
    """An SSP archive as a :class:`~cranefmu.cosim.scenario.Scenario`: :func:`load_ssp` plus the
    metric settings (settle time, limits) that ``export-ssp`` keeps in the archive.

    Raises:
        SspError: As :func:`load_ssp`.
    """
    desc = read_ssp(path)
    metrics = MetricSettings(limits=dict(desc.limits))
    if desc.settle_time is not None:
        metrics.settle_time = desc.settle_time
    return Scenario(path=Path(path), system=load_ssp(path, extract_to=extract_to),
                    metrics=metrics, description=f"SSP archive {Path(path).name}")


def fmpy_parameter_set(path: Path | str) -> Any:
    """The archive's parameter bindings as one fmpy ``ParameterSet`` for ``simulate_ssp``.

    fmpy 0.3.32's :func:`fmpy.ssp.simulation.simulate_ssp` ignores the SSD's
    ParameterBindings and applies only the ``parameter_set`` argument, with names
    ``"<component>.<variable>"`` matched by name prefix. This gathers every component's
    bound values under those names. fmpy sets Real, Integer and Boolean values only (it
    raises for String parameters, and turns the text "false" into true), so String and
    Boolean values are refused here with a message naming them.

    Raises:
        SspError: A String or Boolean parameter is bound (fmpy cannot apply it correctly).
    """
    from fmpy.ssp.ssd import Parameter, ParameterSet

    desc = read_ssp(path)
    names = [c.name for c in desc.components]
    for a in names:
        for b in names:
            if a != b and b.startswith(a):
                # fmpy matches a parameter to a component by name prefix only.
                raise SspError(f"component names {a!r} and {b!r}: fmpy's simulate_ssp would "
                               f"apply {a!r}'s parameters to {b!r}; rename one")
    pset = ParameterSet(name="cranefmu")
    for comp in desc.components:
        for pname, value in comp.parameters.items():
            if isinstance(value, bool | str):
                raise SspError(
                    f"{comp.name}.{pname} = {value!r} is a {type(value).__name__} parameter; "
                    "fmpy's simulate_ssp can set only Real and Integer values")
            typ = "Real" if isinstance(value, float) else "Integer"
            pset.parameters.append(Parameter(name=f"{comp.name}.{pname}", type=typ,
                                             value=value))
    return pset
