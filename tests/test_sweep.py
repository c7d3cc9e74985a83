"""Parameter sweeps: sweep-file checking, variant expansion, derived variables, and real runs
with worker processes, failures and --resume (cranefmu.sweep)."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from cranefmu import sweep as sw
from cranefmu.build import ENTRY_PRELUDE
from cranefmu.cli import main as cli_main
from cranefmu.sweep import mapping, runner

# -- sweep files ----------------------------------------------------------------------------


def _write(tmp_path: Path, text: str, base: str = "base.toml") -> Path:
    (tmp_path / base).write_text("# placeholder scenario\n")
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


GOOD = """
[sweep]
base = "base.toml"
seed = 7
samples = 3
[grid]
"plant.m_load" = {linspace = [100.0, 5100.0, 3]}
rope_length = [0.5, 5.0]
[random.friction_scale]
dist = "uniform"
low = 0.5
high = 1.5
[random.drive_lag]
dist = "normal"
mean = 0.01
std = 0.02
low = 0.0
high = 0.02
[plots]
heatmap = ["plant.m_load", "rope_length"]
"""


def test_good_sweep_file_expands_grid_and_samples(tmp_path: Path) -> None:
    spec = sw.load_sweep(_write(tmp_path, GOOD))
    assert spec.base == (tmp_path / "base.toml").resolve()
    assert dict(spec.grid)["plant.m_load"] == (100.0, 2600.0, 5100.0)
    base = {"plant.m_load": 2100.0, "rope_length": 2.0, "friction_scale": 1.0,
            "drive_lag": 0.01}
    variants = sw.expand_variants(spec, base)
    grid = [v for v in variants if v.kind == "grid"]
    rand = [v for v in variants if v.kind == "random"]
    assert len(grid) == 6 and len(rand) == 3
    assert len({v.id for v in variants}) == 9
    # Grid points hold the Monte Carlo variables at their base values and vice versa.
    assert {(v.values["plant.m_load"], v.values["rope_length"]) for v in grid} == {
        (m, r) for m in (100.0, 2600.0, 5100.0) for r in (0.5, 5.0)}
    assert all(v.values["friction_scale"] == 1.0 and v.values["drive_lag"] == 0.01
               for v in grid)
    assert all(v.values["plant.m_load"] == 2100.0 and v.values["rope_length"] == 2.0
               for v in rand)
    for v in rand:
        assert 0.5 <= v.values["friction_scale"] <= 1.5
        assert 0.0 <= v.values["drive_lag"] <= 0.02  # truncated normal stays in bounds
    # Seeded: the same file gives the same samples; sample i does not depend on the count.
    again = sw.expand_variants(sw.load_sweep(tmp_path / "s.toml"), base)
    assert [v.values for v in again] == [v.values for v in variants]
    more = sw.load_sweep(_write(tmp_path, GOOD.replace("samples = 3", "samples = 5")))
    rand5 = [v for v in sw.expand_variants(more, base) if v.kind == "random"]
    assert [v.values for v in rand5[:3]] == [v.values for v in rand]


def test_product_combines_every_sample_with_every_grid_point(tmp_path: Path) -> None:
    text = GOOD.replace("seed = 7", 'seed = 7\ncombine = "product"')
    spec = sw.load_sweep(_write(tmp_path, text))
    base = {"plant.m_load": 2100.0, "rope_length": 2.0, "friction_scale": 1.0,
            "drive_lag": 0.01}
    variants = sw.expand_variants(spec, base)
    assert len(variants) == 6 * 3 and all(v.kind == "product" for v in variants)
    # The same sample is used at every grid point.
    by_sample: dict[str, set[float]] = {}
    for v in variants:
        by_sample.setdefault(v.id[-5:], set()).add(v.values["friction_scale"])
    assert all(len(s) == 1 for s in by_sample.values())


def test_random_draws_follow_their_distribution(tmp_path: Path) -> None:
    text = """
[sweep]
base = "base.toml"
samples = 2000
[random."plant.m_load"]
dist = "normal"
mean = 2000.0
std = 300.0
"""
    spec = sw.load_sweep(_write(tmp_path, text))
    v = np.array([x.values["plant.m_load"] for x in
                  sw.expand_variants(spec, {"plant.m_load": 2100.0})])
    # Standard error of the mean is 300/sqrt(2000) = 6.7 kg: 5 sigma bounds.
    assert abs(v.mean() - 2000.0) < 34.0
    assert abs(v.std() - 300.0) < 25.0


BAD = [
    ("[sweep]\nbase = 'base.toml'\nsampels = 3\n[grid]\n'plant.m_load' = [1.0]\n",
     "sweep.sampels"),
    ("[sweep]\nbase = 'missing.toml'\n[grid]\n'plant.m_load' = [1.0]\n", "sweep.base"),
    ("[sweep]\nbase = 'base.toml'\n[grid]\nm_load = [1.0]\n", "grid.m_load"),
    ("[sweep]\nbase = 'base.toml'\n[grid]\n'plant.m_load' = []\n", "grid.plant.m_load"),
    ("[sweep]\nbase = 'base.toml'\n[grid]\n'plant.m_load' = {linspace = [1.0, 2.0]}\n",
     "grid.plant.m_load.linspace"),
    ("[sweep]\nbase = 'base.toml'\n[grid]\n'plant.m_load' = ['heavy']\n",
     "grid.plant.m_load[0]"),
    ("[sweep]\nbase = 'base.toml'\nsamples = 2\n[random.drive_lag]\ndist = 'gamma'\n",
     "random.drive_lag.dist"),
    ("[sweep]\nbase = 'base.toml'\nsamples = 2\n[random.drive_lag]\ndist = 'uniform'\n"
     "low = 2.0\nhigh = 1.0\n", "random.drive_lag.high"),
    ("[sweep]\nbase = 'base.toml'\nsamples = 2\n[random.drive_lag]\ndist = 'normal'\n"
     "mean = 1.0\n", "random.drive_lag.std"),
    ("[sweep]\nbase = 'base.toml'\nsamples = 0\n[random.drive_lag]\ndist = 'uniform'\n"
     "low = 1.0\nhigh = 2.0\n", "sweep.samples"),
    ("[sweep]\nbase = 'base.toml'\n[grid]\nrope_length = [1.0]\n[plots]\n"
     "heatmap = ['rope_length', 'plant.m_load']\n", "plots.heatmap"),
    ("[sweep]\nbase = 'base.toml'\n", "grid"),
    ("[sweep]\nbase = 'base.toml'\n[grid]\nrope_length = [1.0]\n[extra]\n", "extra"),
    ("[sweep\nbase = 1", "not valid TOML"),
]


@pytest.mark.parametrize(("text", "key"), BAD)
def test_bad_sweep_files_are_refused_naming_the_key(tmp_path: Path, text: str,
                                                     key: str) -> None:
    with pytest.raises(sw.SweepFileError, match=key.replace("[", r"\[").replace(".", r"\.")):
        sw.load_sweep(_write(tmp_path, text))


def test_bad_sweep_file_exits_2_from_the_command_line(tmp_path: Path, capsys) -> None:
    p = _write(tmp_path, "[sweep]\nbase = 'base.toml'\n[grid]\nrope_length = 3\n")
    assert cli_main(["sweep", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "grid.rope_length" in err and "3" in err


# -- derived variables ------------------------------------------------------------------------


def _info() -> sw.BaseInfo:
    path = json.dumps([{"x": 1.0, "y": 0.0, "z": -2.0}, {"x": 5.0, "y": 1.0, "z": -1.0},
                       {"x": 5.0, "y": 1.0, "z": -3.5, "hold": 1.0}])
    return sw.BaseInfo(
        models={"plant": "CranePlant", "traj": "CraneTrajectory", "ctrl": "CraneController",
                "drive_y": "Drive", "drive_xr": "Drive"},
        params={"plant": {"l_rope0": 2.0, "m_load": 2100.0, "friction_scale": 1.3,
                          "trolley_coulomb": 800.0,
                          "trolley_viscous": 300.0, "trolley_v_stribeck": 0.05,
                          "bridge_right_stribeck": 400.0},
                "traj": {"path": path, "l_rope_min": 0.5, "l_rope_max": 5.0},
                "ctrl": {"trolley_coulomb": 800.0},
                "drive_y": {"T_drive": 0.01}, "drive_xr": {"T_drive": 0.01}},
        units={"plant": {"l_rope0": "m", "m_load": "kg", "trolley_coulomb": "N",
                         "trolley_viscous": "N/(m/s)", "trolley_v_stribeck": "m/s",
                         "bridge_right_stribeck": "N"},
               "traj": {}, "ctrl": {"trolley_coulomb": "N"}, "drive_y": {"T_drive": "s"},
               "drive_xr": {"T_drive": "s"}})


def test_rope_length_sets_plant_and_shifts_the_path_within_the_rope_range() -> None:
    info = _info()
    assert sw.base_value(info, "rope_length") == 2.0
    ov = sw.variant_parameters(info, {"rope_length": 4.0})
    assert ov["plant.l_rope0"] == 4.0
    z = [wp["z"] for wp in json.loads(ov["traj.path"])]
    # Shifted down by 2 m; the last waypoint (-5.5 m) is clipped at l_rope_max = 5 m.
    assert z == pytest.approx([-4.0, -3.0, -5.0])
    wps = json.loads(ov["traj.path"])
    assert wps[2]["hold"] == 1.0 and wps[1]["x"] == 5.0  # everything else unchanged
    z_short = [wp["z"] for wp in json.loads(sw.variant_parameters(
        info, {"rope_length": 0.5})["traj.path"])]
    assert z_short == pytest.approx([-0.5, -0.5, -2.0])  # -1.0 + 1.5 clipped at -0.5


def test_friction_scale_sets_the_plants_factor_not_the_controllers_model() -> None:
    info = _info()
    assert sw.base_value(info, "friction_scale") == 1.3
    assert sw.variant_parameters(info, {"friction_scale": 0.8}) == {"plant.friction_scale": 0.8}


def test_drive_lag_and_plain_parameters() -> None:
    ov = sw.variant_parameters(_info(), {"drive_lag": 0.03, "plant.m_load": 99.0})
    assert ov == {"drive_y.T_drive": 0.03, "drive_xr.T_drive": 0.03, "plant.m_load": 99.0}


def test_unknown_targets_are_refused() -> None:
    info = _info()
    with pytest.raises(sw.SweepFileError, match="grid.plnt.m_load.*unknown instance 'plnt'"):
        mapping._check_target(info, "grid.plnt.m_load", "plnt.m_load")
    with pytest.raises(sw.SweepFileError, match="has no parameter 'mass'"):
        mapping._check_target(info, "grid.plant.mass", "plant.mass")
    no_drive = sw.BaseInfo({"plant": "CranePlant"}, {"plant": {}}, {"plant": {}})
    with pytest.raises(sw.SweepFileError, match="needs a Drive FMU"):
        mapping._check_target(no_drive, "random.drive_lag", "drive_lag")


# -- table ----------------------------------------------------------------------------------


def test_table_has_one_row_per_variant(tmp_path: Path) -> None:
    recs = [{"id": "g0000", "kind": "grid", "values": {"a": 1.0}, "status": "ok", "error": "",
             "metrics": {"max_error_3d": 0.01, "rms": 0.002}, "wall_s": 1.0},
            {"id": "g0001", "kind": "grid", "values": {"a": -1.0}, "status": "failed",
             "error": "ParameterError: m_load = -1", "metrics": {}, "wall_s": 0.1}]
    p = sw.write_table(recs, ["a"], tmp_path / "t.csv")
    rows = list(csv.DictReader(p.open()))
    assert [r["variant"] for r in rows] == ["g0000", "g0001"]
    assert float(rows[0]["max_error_3d"]) == 0.01 and rows[1]["max_error_3d"] == ""
    assert rows[1]["status"] == "failed" and "m_load" in rows[1]["error"]
    assert math.isclose(float(rows[1]["a"]), -1.0)


# -- real runs --------------------------------------------------------------------------------

DRIVE_CHAIN = """
[simulation]
stop = 1.0
step = 0.002
auto_connect = false
[fmus.d1]
path = "{drive}"
[fmus.d1.parameters]
T_drive = 0.05
F_ref = 1000.0
[fmus.d2]
path = "{drive}"
[fmus.d2.parameters]
dF_max = 1.0e5
[[connections]]
from = "d1.F"
to = "d2.F_ref"
"""

SMALL_SWEEP = """
[sweep]
base = "chain.toml"
seed = 11
samples = 2
[grid]
"d1.F_max" = [500.0, 2000.0]
"d2.dF_max" = [1.0e5, -5.0]
[random."d2.T_drive"]
dist = "uniform"
low = 0.01
high = 0.1
[plots]
heatmap = ["d1.F_max", "d2.dF_max"]
metric = "peak_force.d2.F"
"""


def small_sweep(tmp_path: Path, drive: Path) -> sw.SweepSpec:
    """A 2 x 2 grid (one impossible value: dF_max < 0) plus 2 random samples over two
    chained Drive FMUs: d1 follows a 1000 N command saturated at F_max, d2 follows d1."""
    (tmp_path / "chain.toml").write_text(DRIVE_CHAIN.format(drive=drive.as_posix()))
    p = tmp_path / "small_sweep.toml"
    p.write_text(SMALL_SWEEP)
    return sw.load_sweep(p)


def check_small_sweep(outcome: sw.SweepOutcome, in_workers: bool = True) -> None:
    """Every variant recorded once; the impossible ones failed naming the parameter; the
    others reached the saturated command (1 s >> the drive lags, so within 1 N)."""
    import os

    recs = outcome.records
    assert sorted(recs) == ["g0000", "g0001", "g0002", "g0003", "r0000", "r0001"]
    for vid, r in recs.items():
        if in_workers:
            assert r["pid"] != os.getpid()  # ran in a worker process
        if r["values"]["d2.dF_max"] < 0:
            assert r["status"] == "failed"
            assert "dF_max" in r["error"] and "-5" in r["error"]
        else:
            assert r["status"] == "ok", (vid, r["error"])
            expected = min(1000.0, r["values"]["d1.F_max"])
            assert r["metrics"]["peak_force.d2.F"] == pytest.approx(expected, abs=1.0)
    rows = list(csv.DictReader(outcome.csv.open()))
    assert len(rows) == 6 and len({r["variant"] for r in rows}) == 6
    assert {r["variant"]: r["status"] for r in rows} == {
        vid: r["status"] for vid, r in recs.items()}
    r0 = next(r for r in rows if r["variant"] == "r0000")
    assert 0.01 <= float(r0["d2.T_drive"]) <= 0.1
    assert sorted(p.name for p in outcome.plots) == ["heatmap_peak_force.d2.F.png",
                                                     "histogram_peak_force.d2.F.png"]
    assert all(p.stat().st_size > 1000 for p in outcome.plots)


@pytest.mark.slow
def test_small_sweep_with_two_workers_failure_and_resume(tmp_path: Path,
                                                         fmu_paths: dict[str, Path]) -> None:
    spec = small_sweep(tmp_path, fmu_paths["Drive"])
    out = tmp_path / "out"
    outcome = sw.run_sweep(spec, out, workers=2, progress=False)
    check_small_sweep(outcome)
    assert len(outcome.ran) == 6 and outcome.skipped == []
    lines = (out / sw.RESULTS_JSONL).read_text().splitlines()
    assert len(lines) == 6

    # Interrupted sweep: keep 3 finished variants and half a line, then resume.
    kept = lines[:3]
    (out / sw.RESULTS_JSONL).write_text("\n".join(kept) + "\n" + lines[3][:20])
    again = sw.run_sweep(spec, out, workers=2, resume=True, progress=False)
    kept_ids = {json.loads(line)["id"] for line in kept}
    assert set(again.skipped) == kept_ids
    assert sorted(again.ran) == sorted(set(outcome.records) - kept_ids)  # 3 runs, not 6
    check_small_sweep(again)
    new_lines = (out / sw.RESULTS_JSONL).read_text().splitlines()
    assert new_lines[:3] == kept  # finished variants were not run again
    assert len([ln for ln in new_lines if ln.startswith("{") and ln.endswith("}")]) == 6

    # Everything finished: a resume runs nothing; without --resume the folder is refused.
    assert sw.run_sweep(spec, out, workers=2, resume=True, progress=False).ran == []
    with pytest.raises(sw.SweepFileError, match="--resume"):
        sw.run_sweep(spec, out, workers=2, progress=False)


def test_resume_refuses_results_of_another_sweep(tmp_path: Path,
                                                 fmu_paths: dict[str, Path]) -> None:
    spec = small_sweep(tmp_path, fmu_paths["Drive"])
    out = tmp_path / "out"
    rec = {"id": "g0000", "kind": "grid", "values": {"d1.F_max": 123.0, "d2.dF_max": 1e5,
                                                       "d2.T_drive": 0.01},
           "status": "ok", "error": "", "metrics": {}}
    out.mkdir()
    (out / sw.RESULTS_JSONL).write_text(json.dumps(rec) + "\n")
    with pytest.raises(sw.SweepFileError, match="not from this sweep"):
        sw.run_sweep(spec, out, resume=True, progress=False)


def test_names_unknown_to_the_base_scenario_exit_2(tmp_path: Path, capsys,
                                                   fmu_paths: dict[str, Path]) -> None:
    spec = small_sweep(tmp_path, fmu_paths["Drive"])
    for text, key in ((SMALL_SWEEP.replace('"d1.F_max"', '"d3.F_max"'), "grid.d3.F_max"),
                      (SMALL_SWEEP.replace('"d1.F_max"', '"d1.F_maxx"'), "grid.d1.F_maxx"),
                      # drive_lag sets d2.T_drive as well: two variables, one parameter.
                      (SMALL_SWEEP.replace('[random."d2.T_drive"]', "[random.drive_lag]")
                       .replace('"d1.F_max"', '"d2.T_drive"'), "sets d2.T_drive")):
        spec.path.write_text(text)
        assert cli_main(["sweep", str(spec.path), "--out", str(tmp_path / "o")]) == 2
        assert key in capsys.readouterr().err


def test_interrupted_variants_are_not_recorded_and_run_on_resume(
        tmp_path: Path, fmu_paths: dict[str, Path], monkeypatch: pytest.MonkeyPatch) -> None:
    spec = small_sweep(tmp_path, fmu_paths["Drive"])
    out = tmp_path / "out"
    real = runner._run_scenario
    calls: list[float] = []

    def interrupt_big_f_max(base: str, overrides: dict) -> dict:
        calls.append(overrides.get("d1.F_max", math.nan))
        if overrides.get("d1.F_max") == 2000.0:
            raise KeyboardInterrupt
        return real(base, overrides)

    monkeypatch.setattr(runner, "_run_scenario", interrupt_big_f_max)
    first = sw.run_sweep(spec, out, workers=1, progress=False)  # in this process
    assert len(calls) == 6
    assert sorted(first.records) == ["g0000", "g0001", "r0000", "r0001"]  # g0002/3 missing
    monkeypatch.setattr(runner, "_run_scenario", real)
    again = sw.run_sweep(spec, out, workers=2, resume=True, progress=False)
    assert sorted(again.ran) == ["g0002", "g0003"]
    check_small_sweep(again, in_workers=False)


CRASHER = '''"""Test FMU: y = t; its do_step ends the whole process when parameter crash > 0.5."""
''' + ENTRY_PRELUDE + '''import os  # noqa: E402

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real  # noqa: E402


class Crasher(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.crash = 0.0
        self.y = 0.0
        self.register_variable(Real("crash", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.tunable))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        if self.crash > 0.5:
            os._exit(3)  # what a segfault in native code looks like to the master
        self.y = current_time + step_size
        return True
'''


@pytest.mark.slow
def test_a_variant_that_kills_its_worker_fails_alone(tmp_path: Path) -> None:
    import subprocess
    import sys

    (tmp_path / "Crasher.py").write_text(CRASHER)
    subprocess.run([sys.executable, "-c", "import sys; from pythonfmu.builder import "
                    "FmuBuilder; FmuBuilder.build_FMU(sys.argv[1], dest=sys.argv[2])",
                    str(tmp_path / "Crasher.py"), str(tmp_path / "Crasher.fmu")],
                   check=True, capture_output=True, cwd=tmp_path)
    (tmp_path / "base.toml").write_text(
        '[simulation]\nstop = 0.05\nstep = 0.01\n[fmus.c]\npath = "Crasher.fmu"\n')
    (tmp_path / "s.toml").write_text(
        '[sweep]\nbase = "base.toml"\n[grid]\n"c.crash" = [0.0, 0.0, 1.0, 0.0, 0.0]\n')
    out = sw.run_sweep(sw.load_sweep(tmp_path / "s.toml"), tmp_path / "out", workers=2,
                       progress=False)
    status = {vid: r["status"] for vid, r in out.records.items()}
    assert status == {"g0000": "ok", "g0001": "ok", "g0002": "failed", "g0003": "ok",
                      "g0004": "ok"}
    assert "worker process died" in out.records["g0002"]["error"]
    assert len((tmp_path / "out" / sw.RESULTS_JSONL).read_text().splitlines()) == 5
