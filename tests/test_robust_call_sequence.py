"""FMI call sequence errors on every FMU: each is refused with fmi2Error (3), never a crash.

The cases run in a child process (``robust_script.py``): a segfault or heap corruption in
pythonfmu's C layer shows as a failed test with the child's exit code, and the test
checks every call the child reported (not only its exit code).

Why the long run of refusals: pythonfmu 0.7.0 released three references every time a
Python exception reached its C layer (see ``cranefmu.runtime.fmus.base._restore_c_references``);
the second refused call on an instance crashed the host. Forty refusals in a row followed by
normal stepping and freeInstance guard against that coming back.
"""

from __future__ import annotations

import math

import pytest

from robust_script import run_script

MODELS = ("CranePlant", "CraneController", "CraneTrajectory", "Drive")
UNKNOWN_VR = 987654


def md_vrs(fmu_extracted, model: str) -> tuple[int, int | None]:
    """(value reference of some Real output, of a String variable or None)."""
    from fmpy import read_model_description

    md = read_model_description(str(fmu_extracted[model]))
    real = next(v.valueReference for v in md.modelVariables
                if v.causality == "output" and v.type == "Real")
    string = next((v.valueReference for v in md.modelVariables if v.type == "String"), None)
    return real, string


def check(out, script: list[dict], expected: list[int | None]) -> None:
    """Every call reported, with the expected status (None: not checked)."""
    assert len(out.reports) == len(script), out.describe()
    got = [r["status"] for r in out.reports]
    bad = [(i, script[i], got[i], out.reports[i]["log"]) for i, e in enumerate(expected)
           if e is not None and got[i] != e]
    assert not bad, f"unexpected statuses: {bad}\n{out.describe()}"
    assert out.finished, out.describe()


@pytest.mark.parametrize("model", MODELS)
def test_call_sequence_errors_are_refused_with_error_status(fmu_extracted, model: str) -> None:
    real_vr, string_vr = md_vrs(fmu_extracted, model)
    a = {"inst": "a"}
    steps = [
        ({"op": "new", "fmu": model, **a}, 0),
        # doStep before any initialisation, and in initialisation mode.
        ({"op": "dostep", "t": 0.0, "h": 0.01, **a}, 3),
        ({"op": "get_vr", "vrs": [UNKNOWN_VR], **a}, 3),
        ({"op": "setup", **a}, 0),
        ({"op": "enter", **a}, 0),
        ({"op": "dostep", "t": 0.0, "h": 0.01, **a}, 3),
        ({"op": "exit", **a}, 0),
        # Unknown value references and a Real read of a String variable.
        ({"op": "get_vr", "vrs": [UNKNOWN_VR], **a}, 3),
        ({"op": "get_vr", "vrs": [real_vr, UNKNOWN_VR], **a}, 3),
        ({"op": "set_vr", "vrs": [UNKNOWN_VR], "values": [1.0], **a}, 3),
        ({"op": "get_string", "vrs": [UNKNOWN_VR], **a}, 3),
        *([({"op": "get_vr", "vrs": [string_vr], **a}, 3)] if string_vr is not None else []),
        # Bad step sizes.
        ({"op": "dostep", "t": 0.0, "h": 0.0, **a}, 3),
        ({"op": "dostep", "t": 0.0, "h": -0.01, **a}, 3),
        ({"op": "dostep", "t": 0.0, "h": math.nan, **a}, 3),
        ({"op": "dostep", "t": 0.0, "h": math.inf, **a}, 3),
        # None of the refusals broke the instance: it steps and reads normally.
        ({"op": "dostep", "t": 0.0, "h": 0.01, **a}, 0),
        ({"op": "get_vr", "vrs": [real_vr], **a}, 0),
        ({"op": "terminate", **a}, 0),
        # After fmi2Terminate only reset/free are allowed.
        ({"op": "dostep", "t": 0.01, "h": 0.01, **a}, 3),
        ({"op": "reset", **a}, 0),
        ({"op": "init", **a}, 0),
        ({"op": "dostep", "t": 0.0, "h": 0.01, **a}, 0),
        ({"op": "free", **a}, 0),
    ]
    script = [s for s, _ in steps]
    out = run_script({model: fmu_extracted[model]}, script)
    check(out, script, [e for _, e in steps])
    # The step-size refusals say what was wrong.
    first_h = next(i for i, s in enumerate(script) if s.get("h") == 0.0)
    assert "step size" in out.errors(first_h)
    assert "before exitInitializationMode" in out.errors(1)


@pytest.mark.parametrize("model", ("CranePlant", "Drive"))
def test_many_refused_calls_in_a_row_leave_the_instance_working(fmu_extracted,
                                                                model: str) -> None:
    real_vr, _ = md_vrs(fmu_extracted, model)
    n = 40
    script = [{"op": "new", "inst": "a", "fmu": model}, {"op": "init", "inst": "a"},
              *[{"op": "get_vr", "inst": "a", "vrs": [UNKNOWN_VR]} for _ in range(n)],
              *[{"op": "set", "inst": "a", "values": {"max_substep" if model == "CranePlant"
                                                       else "F_max": 1e-3}}
                for _ in range(n)],
              *[{"op": "step", "inst": "a", "h": 0.01} for _ in range(5)],
              {"op": "get_vr", "inst": "a", "vrs": [real_vr]},
              {"op": "terminate", "inst": "a"}, {"op": "free", "inst": "a"},
              # A second instance in the same process after all that.
              {"op": "new", "inst": "b", "fmu": model}, {"op": "init", "inst": "b"},
              {"op": "step", "inst": "b", "h": 0.01}, {"op": "free", "inst": "b"}]
    out = run_script({model: fmu_extracted[model]}, script)
    check(out, script, [0, 0, *[3] * (2 * n), *[0] * 12])
    # The child process exits cleanly too (the double free used to abort it at exit).
    assert out.returncode == 0, out.describe()


@pytest.mark.parametrize("model", MODELS)
def test_refused_calls_leave_the_python_reference_counts_unchanged(fmu_extracted,
                                                                   model: str) -> None:
    # pythonfmu releases three references per exception that reaches its C layer; the
    # FMU gives them back (cranefmu.runtime.fmus.base._restore_c_references). Refusals of four
    # kinds (unknown value reference, fixed parameter after initialisation, refused
    # initialisation after a reset, bad input) must leave every count where it was.
    from cranefmu.build import fmu_class

    fixed = next(s.name for s in fmu_class(model).PARAMS if not s.tunable)
    script = [{"op": "new", "inst": "a", "fmu": model}, {"op": "init", "inst": "a"},
              {"op": "refcounts", "inst": "a"},
              *[{"op": "get_vr", "inst": "a", "vrs": [UNKNOWN_VR]} for _ in range(3)],
              *[{"op": "set", "inst": "a", "values": {fixed: 1.0}} for _ in range(3)],
              {"op": "refcounts", "inst": "a"}]
    expected = [0, 0, 0, 3, 3, 3, 3, 3, 3, 0]
    inputs = fmu_class(model).INPUTS
    if inputs:
        script += [{"op": "set", "inst": "a", "values": {inputs[0].name: math.nan}},
                   {"op": "step", "inst": "a", "h": 0.01}, {"op": "refcounts", "inst": "a"}]
        expected += [0, 3, 0]
    script += [{"op": "free", "inst": "a"}]
    expected += [0]
    out = run_script({model: fmu_extracted[model]}, script)
    check(out, script, expected)
    counts = [r["value"] for r in out.reports if r["op"] == "refcounts"]
    assert all(c == counts[0] for c in counts), counts
    assert out.returncode == 0, out.describe()
