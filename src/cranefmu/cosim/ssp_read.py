"""SSP 1.0 import: read an archive (our own or another tool's) into a master System
(``cranefmu run model.ssp``); what the archive holds is described in :mod:`.ssp`.

Archives from other tools are read as long as they are flat (no nested systems) and use
FMU components.
"""

from __future__ import annotations

import hashlib
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

from .scenario import MetricSettings, Scenario
from .ssp import (
    _CONNECTOR_TYPES,
    MASTER_ANNOTATION,
    NS,
    OSP_ANNOTATION,
    SSD_NAME,
    SspError,
    _parse_value,
    _q,
)
from .system import FmuSpec, System


@dataclass
class SspComponent:
    """One FMU component of an SSD.

    Attributes:
        name: Instance name.
        source: Archive path of its FMU.
        connectors: Connector name -> (kind, FMI type, unit or None).
        parameters: Values from its parameter bindings, typed by the ssv element.
        step: Its own communication step (OSP ``StepSizeHint``) in s, or None.
    """

    name: str
    source: str
    connectors: dict[str, tuple[str, str, str | None]] = field(default_factory=dict)
    parameters: dict[str, float | int | bool | str] = field(default_factory=dict)
    step: float | None = None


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
            for ann in el.findall("ssd:Annotations/ssc:Annotation", NS):
                hint = ann.find("osp:StepSizeHint", NS)
                if ann.get("type") == OSP_ANNOTATION and hint is not None:
                    comp.step = float(hint.get("value", "nan"))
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
        "fmus": [FmuSpec(c.name, fmus[c.source], dict(c.parameters), c.step)
                 for c in desc.components],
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
