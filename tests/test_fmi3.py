"""The FMI 3.0 FMUs: modelDescription (fmpy validate, same interface as FMI 2.0), a plain C
host of ours (tests/c_host/host3.c: no Python in the process, no preload, an empty
environment), fmpy as a Python host, FMU state, refusals, and each pythonfmu3 defect the
build works around (see cranefmu.build.fmi3 and build/native/fmi3_wrapper.c)."""

from __future__ import annotations

import math
import re
import shutil
import subprocess
import zipfile
from pathlib import Path

import fmpy
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from cranefmu.runtime import params as P
from cranefmu.runtime.fmus import binding_class
from test_c_host import Fmu, compile_c, statuses

HOST_SRC = Path(__file__).parent / "c_host" / "host3.c"
CC = shutil.which("gcc") or shutil.which("cc")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler (gcc/cc) to build the C host")


@pytest.fixture(scope="module")
def host3(tmp_path_factory: pytest.TempPathFactory) -> Path:
    headers = Path(fmpy.__file__).parent / "c-code"  # not the copy the wrapper is built with
    return compile_c(HOST_SRC, tmp_path_factory.mktemp("c_host3") / "host3", "-Wextra",
                     "-Werror", f"-I{headers}")


class Fmu3(Fmu):
    """An extracted FMI 3.0 FMU run by the C host (tests/test_c_host.py's helper, with
    FMI 3.0's binary folder, resource path and instantiation token)."""

    TIMEOUT = 120

    def __init__(self, path: Path, root: Path) -> None:
        super().__init__(path, root)
        self.binary = (self.dir / "binaries" / "x86_64-linux"
                       / f"{self.md.coSimulation.modelIdentifier}.so")
        self.resources = f"{self.dir / 'resources'}/"
        self.token = self.md.instantiationToken


@pytest.fixture(scope="module")
def fmus3(fmu3_paths, tmp_path_factory) -> dict[str, Fmu3]:
    root = tmp_path_factory.mktemp("fmi3_fmus")
    return {name: Fmu3(p, root) for name, p in fmu3_paths.items()}


def logs(out: str) -> list[tuple[int, str, str]]:
    """The FMUs' log messages, without the wrapper's note of the Python in use (logged at
    each instantiation in a C host; tests/test_python_search.py checks it) and the model's
    note of its runtime variant (at instantiation; tests/test_compiled.py checks it)."""
    return [(int(s), c, m) for s, c, m in re.findall(r"^log (\d) (\S*) (.*)$", out, re.M)
            if not m.startswith(("cranefmu: using Python", "runtime compiled",
                                 "runtime interpreted"))]


# -- modelDescription ---------------------------------------------------------------------

def test_fmpy_validate_passes(fmu3_paths) -> None:
    for name, path in fmu3_paths.items():
        assert validate_fmu(str(path)) == [], name


def test_same_interface_as_the_fmi2_fmus(fmu3_paths, fmu_paths) -> None:
    """Names, value references, causalities, variabilities, units, ranges and start values
    of the FMI 2.0 FMU, exactly; plus FMI 3.0's one independent variable ``time``."""
    for name in fmu3_paths:
        md3 = read_model_description(str(fmu3_paths[name]))
        md2 = read_model_description(str(fmu_paths[name]))
        v2 = {v.name: v for v in md2.modelVariables}
        v3 = {v.name: v for v in md3.modelVariables}
        assert set(v3) == set(v2) | {"time"}, name
        assert v3["time"].causality == "independent" and v3["time"].unit == "s"
        for n, a in v2.items():
            b = v3[n]
            assert (b.valueReference, b.causality, b.variability) == \
                (a.valueReference, a.causality, a.variability), (name, n)
            assert b.type == {"Real": "Float64", "String": "String"}[a.type], (name, n)
            for attr in ("unit", "description") + (("start",) if a.type == "String" else ()):
                assert getattr(b, attr) == getattr(a, attr), (name, n, attr)
            if a.type == "Real":
                for attr in ("min", "max", "start"):  # the same float ('1200' vs '1200.0')
                    x, y = getattr(a, attr), getattr(b, attr)
                    assert (x is None and y is None) or float(x) == float(y), (name, n, attr)
        assert md3.modelName == md2.modelName == name
        # Start values are the tables' floats exactly (pythonfmu3 writes %.16g).
        for spec in binding_class(name).PARAMS:
            assert float(v3[spec.name].start) == spec.default, (name, spec.name)
        de2, de3 = md2.defaultExperiment, md3.defaultExperiment
        assert (de3.startTime, de3.stopTime, de3.stepSize) == \
            (de2.startTime, de2.stopTime, de2.stepSize)
        outputs = [v.name for v in md3.modelVariables if v.causality == "output"]
        assert [u.variable.name for u in md3.outputs] == outputs
        assert [u.variable.name for u in md3.initialUnknowns] == outputs
        assert all(u.dependencies == [] for u in md3.outputs), name  # no feed-through
        cs = md3.coSimulation
        assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate  # fmpy spells it so
        assert cs.canHandleVariableCommunicationStepSize and not cs.needsExecutionTool
        def base(md):
            keys = ("kg", "m", "s", "A", "K", "mol", "cd", "rad", "factor", "offset")
            return {u.name: tuple(getattr(u.baseUnit, k) for k in keys)
                    for u in md.unitDefinitions}

        assert base(md3) == base(md2) | {"s": (0, 0, 1, 0, 0, 0, 0, 0, 1.0, 0.0)}, name
        if "N" in base(md3):
            assert base(md3)["N"][:3] == (1, 1, -2)


def test_no_cpp_sources_and_both_binaries(fmu3_paths) -> None:
    names = zipfile.ZipFile(fmu3_paths["Drive"]).namelist()
    assert "binaries/x86_64-linux/Drive.so" in names
    assert "binaries/x86_64-linux/Drive.pythonfmu3.so" in names
    assert "binaries/x86_64-windows/Drive.dll" in names
    assert not [n for n in names if n.startswith("sources/")]
    assert not [n for n in names if n.startswith("resources/pythonfmu/")]  # no FMI 2 library


# -- the C host ---------------------------------------------------------------------------

@needs_cc
def test_every_fmu_runs_in_a_c_host_without_python(host3, fmus3) -> None:
    for name, fmu in fmus3.items():
        outputs = [v.name for v in fmu.md.modelVariables if v.causality == "output"]
        h = float(fmu.md.defaultExperiment.stepSize)
        res = fmu.run(host3, "init 0", f"step 10 {h}", "get " + " ".join(outputs), "end")
        assert res.returncode == 0, f"{name}: {res.stdout}{res.stderr}"
        assert "version 3.0" in res.stdout and "freed" in res.stdout, res.stdout
        assert all(s == 0 for _, s in statuses(res.stdout)), res.stdout
        vals = fmu.values(res.stdout)
        assert set(vals) == set(outputs)
        assert all(math.isfinite(v[0]) for v in vals.values()), vals


@needs_cc
def test_drive_follows_the_first_order_lag(host3, fmus3) -> None:
    d = fmus3["Drive"]
    res = d.run(host3, "set T_drive 0.05", "set dF_max 1e9", "set F_ref 1000", "init 0",
                "step 10 0.01", "get F time", "end")
    assert res.returncode == 0, res.stdout + res.stderr
    v = d.values(res.stdout)
    assert v["F"] == [pytest.approx(1000 * (1 - math.exp(-0.1 / 0.05)), rel=1e-12)]
    assert v["time"] == [pytest.approx(0.1, abs=1e-15)]


@needs_cc
def test_start_time_reaches_the_model(host3, fmus3) -> None:
    """pythonfmu3 drops fmi3EnterInitializationMode's startTime; the wrapper passes it on."""
    tr = fmus3["CraneTrajectory"]
    res = tr.run(host3, "init 5", "get x_ref time", "step 1 0.01", "get x_ref", "end")
    assert res.returncode == 0, res.stdout + res.stderr
    b = binding_class("CraneTrajectory")
    from cranefmu.runtime.trajectory import REFERENCE_PATH, Trajectory

    model = Trajectory.from_path(REFERENCE_PATH, **P.defaults(b.PARAMS))
    v = tr.values(res.stdout)
    assert v["time"] == [5.0]
    assert v["x_ref"] == [model.evaluate(5.0)["x_ref"], model.evaluate(5.01)["x_ref"]]


@needs_cc
def test_do_step_output_flags_are_set(host3, fmus3) -> None:
    """pythonfmu3 leaves eventHandlingNeeded/earlyReturn unset; the host pre-sets them true."""
    res = fmus3["Drive"].run(host3, "init 0", "step 3 0.01", "end")
    m = re.search(r"^status doStep 0 after 3 steps t \S+ flags (\d) (\d) (\d) last (\S+)",
                  res.stdout, re.M)
    assert m, res.stdout
    assert m.groups()[:3] == ("0", "0", "0")
    assert float(m.group(4)) == pytest.approx(0.03, abs=1e-15)


@needs_cc
def test_fmu_state_with_hidden_state_and_serialisation(host3, fmus3) -> None:
    """The plant's sensor noise generator and integrator are hidden state: a restored state
    (in memory, and through serialise/free/deserialise) continues bit for bit."""
    p = fmus3["CranePlant"]
    res = p.run(host3, "set noise_seed 7", "set noise_std_position 1e-3",
                "set noise_std_velocity 1e-3", "set F_trolley 2000", "set v_hoist_ref 0.1",
                "init 0",
                "step 20 0.001", "save", "step 30 0.001", "get x_trolley phi_x F_rope",
                "restore", "step 30 0.001", "get x_trolley phi_x F_rope", "roundtrip",
                "restore", "step 30 0.001", "get x_trolley phi_x F_rope", "end")
    assert res.returncode == 0, res.stdout + res.stderr
    assert "freed state null" in res.stdout
    assert all(s == 0 for _, s in statuses(res.stdout)), res.stdout
    v = p.values(res.stdout)
    for name, (a, b, c) in v.items():
        assert a == b == c, (name, a, b, c)
    assert v["x_trolley"][0] != 4.0  # it moved


# -- refusals -----------------------------------------------------------------------------

@needs_cc
def test_refusals_are_fmi3_error_with_the_message(host3, fmus3) -> None:
    d = fmus3["Drive"]
    res = d.run(host3, "init 0", "set F_ref 100", "step 3 0.01", "set F_ref nan", "step 1 0.01",
                "set F_max 1", "set time 3", "end")
    assert res.returncode == 0, res.stdout + res.stderr
    st = statuses(res.stdout)
    assert ("doStep", 3) in st  # refused step: fmi3Error, not fmi3Discard (2)
    assert [s for n, s in st if n == "setFloat64"] == [0, 0, 3, 3]  # not fmi3Fatal (4)
    assert st[-1] == ("terminate", 0)
    msgs = logs(res.stdout)
    assert all(s == 3 and c == "logStatusError" for s, c, _ in msgs), msgs
    step = [m for _, _, m in msgs if "F_ref" in m]
    assert step and "t = 0.03" in step[0] and "nan" in step[0]
    assert [m for _, _, m in msgs if "'F_max'" in m and "may not change after initialisation" in m]
    assert [m for _, _, m in msgs if "'time'" in m and "independent variable" in m]


@needs_cc
def test_refused_initialisation_then_a_fresh_instance(host3, fmus3) -> None:
    d = fmus3["Drive"]
    res = d.run(host3, "set T_drive -1", "init 0", "new", "set F_ref 10", "init 0",
                "step 1 0.01", "get F", "reset", "init 0", "step 1 0.01", "end")
    assert res.returncode == 0, res.stdout + res.stderr
    st = statuses(res.stdout)
    assert ("exitInitializationMode", 3) in st
    assert "T_drive" in res.stdout and "[0, 10]" in res.stdout
    assert d.values(res.stdout)["F"] == [pytest.approx(10 * (1 - math.exp(-1.0)), rel=1e-12)]
    assert ("reset", 0) in st and st[-1] == ("terminate", 0)


@needs_cc
def test_unsupported_functions_refuse_instead_of_aborting_the_host(host3, fmus3) -> None:
    """pythonfmu3 throws a C++ exception through C there (std::terminate: the host dies)."""
    res = fmus3["Drive"].run(host3, "unsupported", "init 0", "step 1 0.01", "end")
    assert res.returncode == 0, res.stdout + res.stderr
    st = dict(statuses(res.stdout))
    for fn in ("getFloat32", "getBinary", "getClock", "updateDiscreteStates",
               "getDirectionalDerivative", "enterConfigurationMode"):
        assert st[fn] == 3, fn
    assert st["getFloat32"] == 3 and ("getFloat32", 0) in statuses(res.stdout.replace(
        "getFloat32-empty", "getFloat32"))  # zero value references: nothing to refuse
    assert "no Float32 variables" in res.stdout and "not supported" in res.stdout
    assert st["doStep"] == 0  # the instance still works


@needs_cc
def test_bad_state_bytes_are_refused_and_the_instance_goes_on(host3, fmus3) -> None:
    d = fmus3["Drive"]
    res = d.run(host3, "set F_ref 50", "init 0", "step 2 0.01", "garbage", "garbage",
                "garbage", "step 2 0.01", "get F", "end")
    assert res.returncode == 0, res.stdout + res.stderr
    assert re.findall(r"^status garbage (\d) (\d) (\d)", res.stdout, re.M) == \
        [("3", "3", "0")] * 3  # refused by the header check, before pythonfmu3 decodes
    assert len([m for _, _, m in logs(res.stdout)
                if "fmi3DeserializeFMUState: 5 bytes are not a cranefmu FMU state" in m]) == 3
    assert d.values(res.stdout)["F"] == [pytest.approx(50 * (1 - math.exp(-0.04 / 0.01)))]
    assert "corrupted" not in res.stderr and "double free" not in res.stderr


@needs_cc
def test_debug_log_categories_keep_the_refusal_messages(host3, fmus3) -> None:
    """pythonfmu3 logs exceptions with category "" which its own filter would drop."""
    res = fmus3["Drive"].run(host3, "debuglog logStatusError", "init 0", "set F_max 1", "end")
    assert [m for _, c, m in logs(res.stdout) if "F_max" in m and c == "logStatusError"]


@needs_cc
def test_repeated_refusals_leave_the_process_intact(host3, fmus3) -> None:
    """Python exceptions in pythonfmu3's C layer (reference counts), a fresh instance and
    process exit (its interpreter state freed twice): no crash, exit code 0."""
    f = fmus3["CranePlant"]
    fixed = next(s.name for s in binding_class("CranePlant").PARAMS if not s.tunable)
    res = f.run(host3, "init 0", f"set {fixed} 1", f"set {fixed} 2", f"set {fixed} 3",
                "step 2 0.001", "new", "init 0", "step 2 0.001", "end")
    assert res.returncode == 0, res.stdout + res.stderr
    assert [s for n, s in statuses(res.stdout) if n == "setFloat64"] == [3, 3, 3]
    assert "corrupted" not in res.stderr and "double free" not in res.stderr


# -- a Python host ------------------------------------------------------------------------

def test_fmpy_simulates_the_fmi3_drive(fmu3_paths) -> None:
    res = fmpy.simulate_fmu(str(fmu3_paths["Drive"]), start_time=0.0, stop_time=0.1,
                            output_interval=0.01, start_values={"F_ref": 500.0,
                                                                "dF_max": 1e9})
    T = binding_class("Drive").PARAMS[0]
    assert T.name == "T_drive"
    expected = 500.0 * (1.0 - math.exp(-res["time"][-1] / T.default))
    assert res["F"][-1] == pytest.approx(expected, rel=1e-9)


# -- the binding itself (Python level) ----------------------------------------------------

def _instances(name: str):
    import tempfile

    from cranefmu.runtime.fmus import fmu_class

    kw = {"instance_name": "b", "resources": tempfile.mkdtemp()}
    return fmu_class(name, 2)(**kw), fmu_class(name, 3)(**kw)


@pytest.mark.parametrize("name", ["Drive", "CranePlant", "CraneController", "CraneTrajectory"])
def test_fmi3_binding_behaves_as_the_fmi2_binding(name: str) -> None:
    """Same value references, outputs bit for bit over steps, the same refusal messages."""
    s2, s3 = _instances(name)
    vr2 = {v.name: k for k, v in s2.vars.items()}
    vr3 = {v.name: k for k, v in s3.vars.items() if v.name != "time"}
    assert vr2 == vr3
    b = binding_class(name)
    reals = [vr2[v.name] for v in (*b.PARAMS, *b.INPUTS, *b.OUTPUTS)]
    for s in (s2, s3):
        s.setup_experiment(0.0)
        s.enter_initialization_mode()
        s.exit_initialization_mode()
    assert s2.get_real(reals) == s3.get_float64(reals)
    inputs = [vr2[v.name] for v in b.INPUTS]
    for k in range(5):
        values = [float(v.start) + 0.1 * (k + 1) for v in b.INPUTS]
        s2.set_real(inputs, values)
        s3.set_float64(inputs, values)
        assert s2.do_step(k * 1e-3, 1e-3) == s3.do_step(k * 1e-3, 1e-3) is True
        assert s2.get_real(reals) == s3.get_float64(reals)
    # The fast path reads as pythonfmu3's own getters.
    from pythonfmu3 import Fmi3Slave

    assert s3.get_float64(reals) == Fmi3Slave.get_float64(s3, reals)
    # The same refusals with the same messages (FMI prefix aside).
    fixed = next(p for p in b.PARAMS if not p.tunable)
    msgs = []
    for s, setter in ((s2, s2.set_real), (s3, s3.set_float64)):
        with pytest.raises(Exception, match=fixed.name):
            setter([vr2[fixed.name]], [fixed.default])
        s.terminate()
        assert s.do_step(1.0, 1e-3) is False
        msgs.append([m.msg.replace("fmi2", "fmiN").replace("fmi3", "fmiN")
                     for m in s.log_queue])
    # The runtime variant at instantiation (tests/test_compiled.py), then the two refusals.
    assert msgs[0] == msgs[1] and len(msgs[0]) == 3 and msgs[0][0].startswith("runtime ")


def test_fmi3_state_bytes_round_trip_and_refuse_other_models() -> None:
    from cranefmu.runtime.errors import CraneError

    d2, d3 = _instances("Drive")
    d3.exit_initialization_mode()
    blob = d3._fmu_state_to_bytes(d3._get_fmu_state())
    state = d3._fmu_state_from_bytes(blob)
    assert state == d3._get_fmu_state()
    _, p3 = _instances("CranePlant")
    with pytest.raises(CraneError, match="does not have"):
        p3._set_fmu_state(state)
    with pytest.raises(CraneError, match="not an FMU state"):
        p3._set_fmu_state(p3._fmu_state_from_bytes(b"[1, 2]"))


def test_fmi3_fmu_runs_where_pythonfmu_cannot_be_imported(fmu3_paths) -> None:
    """An FMI 3.0 FMU carries pythonfmu3 only: it must not need pythonfmu (FMI 2.0)."""
    import sys

    code = ("import sys; sys.modules['pythonfmu'] = None; import fmpy; "
            f"r = fmpy.simulate_fmu({str(fmu3_paths['Drive'])!r}, stop_time=0.05, "
            "start_values={'F_ref': 10.0}); print(r['F'][-1])")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=False)
    assert res.returncode == 0, res.stderr
    assert float(res.stdout.split()[-1]) == pytest.approx(10.0 * (1 - math.exp(-0.05 / 0.01)))


# -- a demanding host: the worst cases, without Python in the host ---------------------------

@needs_cc
def test_spoilt_states_three_times_each_are_refused_before_decoding(host3, fmus3) -> None:
    """Truncated, bit-flipped and foreign (another token in the header) serialized states:
    fmi3Error with the header check's reason, no state created, the instance goes on."""
    d = fmus3["Drive"]
    bad = [f"bad {how}" for how in ("truncated", "flipped", "foreign") for _ in range(3)]
    res = d.run(host3, "set F_ref 50", "init 0", "step 2 0.01", "save", *bad, "step 2 0.01",
                "get F", "end")
    assert res.returncode == 0, res.stdout + res.stderr
    assert re.findall(r"^status bad (\d) (\w+)", res.stdout, re.M) == [("3", "null")] * 9
    msgs = [m for _, _, m in logs(res.stdout)]
    assert len(msgs) == 9, msgs  # one message per failure
    for text, k in (("truncated or padded state", 3), ("checksum mismatch", 3),
                    ("a state from another FMU", 3)):
        assert sum(text in m for m in msgs) == k, msgs
    assert d.values(res.stdout)["F"] == [pytest.approx(50 * (1 - math.exp(-0.04 / 0.01)))]


@needs_cc
def test_bad_step_arguments_and_null_arrays_are_refused(host3, fmus3) -> None:
    d = fmus3["Drive"]
    res = d.run(host3, "init 0", "step 1 0.01", "stepat nan 0.01", "stepat 0.01 -1",
                "stepat 0.01 inf", "stepat -1 0.01", "stepat 7 0.01", "nullset",
                "step 1 0.01", "end")
    assert res.returncode == 0, res.stdout + res.stderr
    st = statuses(res.stdout)
    assert [s for n, s in st if n == "doStepAt"] == [3] * 5
    assert ("nullset", 3) in st and ("doStep", 0) in st and st[-1] == ("terminate", 0)
    msgs = [m for _, _, m in logs(res.stdout)]
    assert len(msgs) == 6, msgs
    assert "currentCommunicationPoint = nan" in msgs[0]
    assert "communicationStepSize = -1" in msgs[1] and "communicationStepSize = inf" in msgs[2]
    assert "currentCommunicationPoint = -1" in msgs[3]
    assert "the FMU is at t = 0.01" in msgs[4]
    assert "NULL with nValueReferences = 1" in msgs[5]


@needs_cc
def test_errors_reach_the_logger_with_logging_off_and_the_state_machine_holds(host3,
                                                                              fmus3) -> None:
    """loggingOn = false: the refused initialisation still says why (once); afterwards the
    instance is in the error state, which allows no step, set or terminate."""
    d = fmus3["Drive"]
    res = d.run(host3, "quiet", "set F_ref nan", "init 0", "step 1 0.01", "set F_ref 1",
                "end")
    assert res.returncode == 0, res.stdout + res.stderr
    st = statuses(res.stdout)
    assert ("exitInitializationMode", 3) in st
    msgs = logs(res.stdout)
    assert all(s == 3 and c == "logStatusError" for s, c, _ in msgs), msgs
    init = [m for _, _, m in msgs if m.startswith("fmi3ExitInitializationMode")]
    assert len(init) == 1 and "'F_ref' = nan" in init[0] and "Error(" not in init[0]
    assert [m for _, _, m in msgs if m.startswith("fmi3DoStep: not allowed in state error")]
    assert [m for _, _, m in msgs if m.startswith("fmi3Terminate: not allowed in state error")]


@needs_cc
def test_calls_before_initialisation_are_refused(host3, fmus3) -> None:
    d = fmus3["Drive"]
    res = d.run(host3, "step 1 0.01", "get F", "init 0", "step 1 0.01", "end")
    assert res.returncode == 0, res.stdout + res.stderr
    msgs = [m for _, _, m in logs(res.stdout)]
    assert msgs[0].startswith("fmi3DoStep: not allowed in state Instantiated")
    assert msgs[1].startswith("fmi3GetFloat64: not allowed in state Instantiated")
    assert statuses(res.stdout)[-1] == ("terminate", 0)


@needs_cc
def test_set_on_outputs_wrong_type_and_unknown_references_are_refused(host3, fmus3) -> None:
    """Checked against the variable table before pythonfmu3 (which accepted a set on an
    output and answered the others with Python exception text)."""
    d = fmus3["Drive"]
    res = d.run(host3, "set F 1", "init 0", "set F 3", "setint F_ref 1", "set 9999 1",
                "step 1 0.01", "get F", "end")
    assert res.returncode == 0, res.stdout + res.stderr
    st = statuses(res.stdout)
    assert [s for n, s in st if n in ("setFloat64", "setInt32")] == [3, 3, 3, 3]
    msgs = [m for _, _, m in logs(res.stdout)]
    assert len(msgs) == 4, msgs
    assert all("'F' (vr " in m and "it is an output" in m for m in msgs[:2])
    assert "is a Float64, not a Int32; use fmi3SetFloat64" in msgs[2]
    assert "unknown value reference 9999" in msgs[3]
    assert not [m for m in msgs if "Error(" in m]
    assert d.values(res.stdout)["F"] == [0.0]  # the refused sets changed nothing
