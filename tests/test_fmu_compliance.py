"""Every built FMU passes fmpy's validation and declares what co-simulation tools need."""

from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest
from fmpy.validation import validate_fmu

from cranefmu.build import BASE_UNITS, available_fmus, fmu_class, parse_unit

NAMES = available_fmus()


def model_description(path: Path) -> ET.Element:
    with zipfile.ZipFile(path) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


@pytest.mark.parametrize("name", NAMES)
def test_fmpy_validate_finds_no_problems(fmu_paths, name: str) -> None:
    assert validate_fmu(str(fmu_paths[name])) == []
    fmpy_cli = Path(sys.executable).with_name("fmpy")
    res = subprocess.run([str(fmpy_cli), "validate", str(fmu_paths[name])],
                         capture_output=True, text=True, timeout=60, check=False)
    assert res.returncode == 0, res.stdout + res.stderr


@pytest.mark.parametrize("name", NAMES)
def test_every_real_has_a_defined_si_unit(fmu_paths, name: str) -> None:
    root = model_description(fmu_paths[name])
    defined = {}
    for u in root.iter("Unit"):
        base = u.find("BaseUnit")
        assert base is not None, f"unit {u.get('name')} has no BaseUnit"
        defined[u.get("name")] = base.attrib
    specs = fmu_class(name).variable_specs()
    reals = [sv for sv in root.iter("ScalarVariable") if sv.find("Real") is not None]
    assert reals
    for sv in reals:
        unit = sv.find("Real").get("unit")
        assert unit in defined, f"{sv.get('name')}: unit {unit!r} not in UnitDefinitions"
        # The declared unit is the one of the model's table, and its base-unit exponents
        # are those of the independent parser.
        assert unit == specs[sv.get("name")].unit
        dim = parse_unit(unit)
        exps = {b: int(defined[unit].get(b, "0")) for b in BASE_UNITS}
        assert tuple(exps[b] for b in BASE_UNITS) == dim.exponents
    # Only units in use are defined.
    assert set(defined) == {sv.find("Real").get("unit") for sv in reals}


def test_base_unit_exponents_of_common_units(fmu_paths) -> None:
    root = model_description(fmu_paths["Drive"])
    units = {u.get("name"): u.find("BaseUnit").attrib for u in root.iter("Unit")}
    assert units["N"] == {"kg": "1", "m": "1", "s": "-2"}
    assert units["N/s"] == {"kg": "1", "m": "1", "s": "-3"}
    assert units["s"] == {"s": "1"}


@pytest.mark.parametrize("name", NAMES)
def test_model_structure_and_capabilities(fmu_paths, name: str) -> None:
    root = model_description(fmu_paths[name])
    svs = list(root.find("ModelVariables"))
    outputs = {i + 1 for i, sv in enumerate(svs) if sv.get("causality") == "output"}
    assert outputs
    ms = root.find("ModelStructure")
    out_unknowns = ms.find("Outputs").findall("Unknown")
    assert {int(u.get("index")) for u in out_unknowns} == outputs
    # Outputs are computed in doStep: no direct feed-through from inputs.
    assert all(u.get("dependencies") == "" for u in out_unknowns)
    assert {int(u.get("index")) for u in ms.find("InitialUnknowns")} == outputs

    cs = root.find("CoSimulation")
    assert cs.get("needsExecutionTool") == "false"
    assert cs.get("canHandleVariableCommunicationStepSize") == "true"
    assert cs.get("canGetAndSetFMUstate") == "true"  # proven in test_fmu_state.py
    assert cs.get("canSerializeFMUstate") == "true"
    assert cs.get("modelIdentifier") == name

    de = root.find("DefaultExperiment")
    cls = fmu_class(name)
    assert float(de.get("stepSize")) == cls.DEFAULT_STEP
    assert float(de.get("stopTime")) == cls.DEFAULT_STOP
    assert float(de.get("startTime")) == 0.0
    assert "cranefmu" in root.get("generationTool")
    assert "cranefmu_" in root.get("description")


@pytest.mark.parametrize("name", NAMES)
def test_causality_variability_and_start_values_are_consistent(fmu_paths, name: str) -> None:
    root = model_description(fmu_paths[name])
    specs = fmu_class(name).variable_specs()
    for sv in root.iter("ScalarVariable"):
        typ = sv[0]
        causality = sv.get("causality")
        if causality == "output":
            assert sv.get("initial") == "calculated" and "start" not in typ.attrib
            assert sv.get("variability") == "continuous"
        elif causality == "input":
            assert "start" in typ.attrib and sv.get("variability") == "continuous"
        elif causality == "parameter":
            assert sv.get("variability") in ("fixed", "tunable")
            assert "start" in typ.attrib
        if typ.tag == "Real" and causality in ("input", "parameter"):
            spec = specs[sv.get("name")]
            start = float(typ.get("start"))
            default = getattr(spec, "default", getattr(spec, "start", None))
            assert start == default
            lo, hi = typ.get("min"), typ.get("max")
            if lo is not None:
                assert float(lo) <= start
            if hi is not None:
                assert start <= float(hi)
