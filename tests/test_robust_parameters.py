"""Parameters through fmpy: every ParamSpec of every FMU below its minimum, above its maximum,
at an open bound and NaN; controller design parameters that break the IDA-PBC conditions;
fixed parameters set after initialisation.

The FMU accepts setReal before initialisation and refuses at exitInitializationMode with
fmi2Error (3) and a log message that names the parameter, the value and the allowed range
(``ParamSpec.range_text()``). One instance per FMU serves all cases: fmi2Reset between them
(which restores the defaults, checked at the end by a clean initialisation). The calls run
in a child process (``robust_script.py``).
"""

from __future__ import annotations

import math

import pytest

from cranefmu.build import fmu_class
from cranefmu.runtime.params import ParamSpec
from robust_script import run_script

MODELS = ("CranePlant", "CraneController", "CraneTrajectory", "Drive")


def bad_values(spec: ParamSpec) -> list[tuple[str, float]]:
    """(label, value) outside the spec's range: below/at an open minimum, above/at an open
    maximum, NaN. The distances are relative to the bound so they are far outside."""
    out = []
    if math.isfinite(spec.min):
        out.append(("below min", spec.min - max(1.0, abs(spec.min))))
        if spec.min_open:
            out.append(("at open min", spec.min))
    if math.isfinite(spec.max):
        out.append(("above max", spec.max + max(1.0, abs(spec.max))))
        if spec.max_open:
            out.append(("at open max", spec.max))
    out.append(("nan", math.nan))
    return out


def value_texts(v: float) -> set[str]:
    return {repr(v), f"{v:g}", f"{v:.6g}"}


def refusal_script(cases: list[dict[str, float | str]]) -> list[dict]:
    """new; per case: set, setup, enter, exit (the refusal at index base + 3), reset; at the
    end a clean initialisation after the last reset."""
    script: list[dict] = [{"op": "new", "inst": "a", "fmu": None}]
    for values in cases:
        script += [{"op": "set", "inst": "a", "values": values}, {"op": "setup", "inst": "a"},
                   {"op": "enter", "inst": "a"}, {"op": "exit", "inst": "a"},
                   {"op": "reset", "inst": "a"}]
    script += [{"op": "setup", "inst": "a"}, {"op": "enter", "inst": "a"},
               {"op": "exit", "inst": "a"}, {"op": "free", "inst": "a"}]
    return script


def run_refusals(fmu_extracted, model: str, cases: list[dict]):
    script = refusal_script(cases)
    script[0]["fmu"] = model
    out = run_script({model: fmu_extracted[model]}, script, timeout=240)
    assert len(out.reports) == len(script), out.describe()
    n = len(script)
    # After the last reset the defaults are back: initialisation succeeds.
    assert [out.status(i) for i in range(n - 4, n)] == [0, 0, 0, 0], out.describe()
    return out


@pytest.mark.parametrize("model", MODELS)
def test_every_parameter_out_of_range_is_refused_at_initialisation(fmu_extracted,
                                                                   model: str) -> None:
    specs = fmu_class(model).PARAMS
    cases = [(s, label, v) for s in specs for label, v in bad_values(s)]
    out = run_refusals(fmu_extracted, model, [{s.name: v} for s, _, v in cases])
    problems = []
    for k, (spec, label, v) in enumerate(cases):
        base = 1 + 5 * k
        st = [out.status(base + j) for j in range(5)]
        msg = out.errors(base + 3)
        what = f"{spec.name} {label} ({v!r}): statuses {st}, message {msg!r}"
        if st != [0, 0, 0, 3, 0]:
            problems.append(what)
        elif not (f"'{spec.name}'" in msg and spec.range_text() in msg
                  and any(t in msg for t in value_texts(v))):
            problems.append(what)
    assert not problems, f"{len(problems)} of {len(cases)} cases:\n" + "\n".join(problems)


def test_design_parameters_breaking_the_ida_pbc_conditions_are_refused(fmu_extracted) -> None:
    cases = [
        # gamma > 0 needs l_s c1 > g c3: too slow a sway and position pole pair.
        ({"pbc_f_sway": 0.3, "pbc_f_pos": 0.3}, "gamma > 0"),
        # Position poles too slow for the longest rope: the pole bound fails.
        ({"pbc_f_sway": 4.0, "pbc_f_pos": 0.3}, "pole bound"),
        # A longer scheduled rope range with the default design: pole bound at long ropes.
        ({"l_rope_max": 100.0, "pbc_f_pos": 0.3, "pbc_f_sway": 4.0}, "pole bound"),
    ]
    out = run_refusals(fmu_extracted, "CraneController", [c for c, _ in cases])
    for k, (values, condition) in enumerate(cases):
        base = 1 + 5 * k
        assert [out.status(base + j) for j in range(5)] == [0, 0, 0, 3, 0], values
        msg = out.errors(base + 3)
        assert condition in msg, msg
        for name, v in values.items():
            if name.startswith("pbc_"):
                # The message names each design parameter with its value and range.
                spec = {s.name: s for s in fmu_class("CraneController").PARAMS}[name]
                assert f"{name} = {v:g}" in msg and spec.range_text() in msg, (name, msg)


@pytest.mark.parametrize("model", MODELS)
def test_fixed_parameters_cannot_change_after_initialisation(fmu_extracted,
                                                             model: str) -> None:
    cls = fmu_class(model)
    fixed = [s for s in cls.PARAMS if not s.tunable]
    strings = list(cls.STRING_PARAMS)
    script: list[dict] = [{"op": "new", "inst": "a", "fmu": model}, {"op": "init", "inst": "a"}]
    for s in fixed:
        # A value inside the range and different from the default: only the timing is wrong.
        v = (s.default + min(1.0, 0.5 * (s.max - s.default)) if s.max > s.default
             else s.default - min(1.0, 0.5 * (s.default - s.min)))
        script.append({"op": "set", "inst": "a", "values": {s.name: v}})
    for s in strings:
        script.append({"op": "set", "inst": "a", "values": {s.name: s.default + " "}})
    names = [s.name for s in fixed]
    script += [{"op": "get", "inst": "a", "names": names},
               {"op": "step", "inst": "a", "h": 0.01},
               {"op": "terminate", "inst": "a"}, {"op": "free", "inst": "a"}]
    out = run_script({model: fmu_extracted[model]}, script)
    assert len(out.reports) == len(script), out.describe()
    for k, s in enumerate([*fixed, *strings]):
        i = 2 + k
        assert out.status(i) == 3, (s.name, out.reports[i])
        msg = out.errors(i)
        assert f"'{s.name}'" in msg and "after initialisation" in msg, (s.name, msg)
    g = 2 + len(fixed) + len(strings)
    # The refused values did not stick, and the instance still steps and terminates.
    assert out.reports[g]["value"] == pytest.approx([s.default for s in fixed], rel=0, abs=0)
    assert [out.status(g + j) for j in (1, 2, 3)] == [0, 0, 0], out.describe()


#: Values each inside its own range but inconsistent together: (model, values, the field
#: the refusal names, its value as printed, the allowed range it states).
CROSS_CHECKS = [
    ("CranePlant", {"y_trolley0": 4.33}, "y_trolley0", "4.33", "[-4.3, 4.3] m"),
    ("CranePlant", {"l_rope0": 0.5, "l_rope_min": 0.6}, "l_rope0", "0.5", "[0.6, 5.5] m"),
    ("CranePlant", {"l_rope_min": 3.0, "l_rope_max": 2.5, "l_rope0": 2.7}, "l_rope_max", "2.5",
     "(3, 100] m"),
    ("CranePlant", {"x_min": 10.0, "x_max": 5.0, "x_bridge0": 7.0}, "x_max", "5", "(10, 1e4] m"),
    ("CranePlant", {"x_bridge0": 31.0}, "x_bridge0", "31", "[0, 30] m"),
    ("CranePlant", {"noise_seed": 1.5}, "noise_seed", "1.5", "[0, 4294967295]"),
    ("CraneController", {"m_load_min": 3000.0, "m_load_max": 2000.0}, "m_load_min", "3000",
     "'m_load_max' = 2000 kg"),
    ("CraneController", {"l_rope_min": 3.0, "l_rope_max": 2.0}, "l_rope_min", "3",
     "'l_rope_max' = 2 m"),
    ("CraneController", {"workspace_y_margin": 5.0}, "workspace_y_margin", "5",
     "l_bridge/2 = 4.35 m"),
]


@pytest.mark.parametrize("model", ("CranePlant", "CraneController"))
def test_inconsistent_parameter_combinations_are_refused(fmu_extracted, model: str) -> None:
    cases = [c for c in CROSS_CHECKS if c[0] == model]
    out = run_refusals(fmu_extracted, model, [values for _, values, *_ in cases])
    for k, (_, values, field, text, rng) in enumerate(cases):
        base = 1 + 5 * k
        assert [out.status(base + j) for j in range(5)] == [0, 0, 0, 3, 0], values
        msg = out.errors(base + 3)
        assert f"'{field}' = {text}" in msg and rng in msg, (values, msg)
