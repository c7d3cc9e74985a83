"""Sweep ``[cases]``: named variants with their own overrides (an error budget).

Parsing and expansion of the shipped error-budget file, the overrides a case's task
carries (its own over ``[set]``), the Markdown case table, refusals naming the key, and a
small sweep of two cases over a Drive chain whose peak force is known.
"""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from cranefmu import sweep as sw
from cranefmu.sweep.report import case_table
from test_sweep import DRIVE_CHAIN

REPO = Path(__file__).resolve().parents[1]


def test_error_budget_file_expands_its_cases() -> None:
    spec = sw.load_sweep(REPO / "sim_configs" / "sweep_error_budget.toml")
    names = [n for n, _ in spec.cases]
    assert names == ["none", "latency_10ms", "angle_lag_5ms", "elastic_rope", "load_force",
                     "drives_20ms_5ms", "controller_4ms", "all", "all_compensation_off"]
    variants = sw.expand_variants(spec, {})
    assert [v.id for v in variants] == [f"c{i:02d}" for i in range(9)]
    assert all(v.kind == "case" for v in variants)
    lat = variants[1]
    assert lat.case == "latency_10ms"
    assert lat.overrides == {"plant.sensor_delay": 0.01, "controller.measurement_delay": 0.01}
    # The "all" case undoes every [set] entry that switches an effect off.
    assert set(spec.fixed) == set(dict(spec.cases)["all"])


def test_case_overrides_win_over_set(tmp_path: Path, fmu_paths) -> None:
    (tmp_path / "chain.toml").write_text(DRIVE_CHAIN.format(drive=fmu_paths["Drive"].as_posix()))
    p = tmp_path / "cases.toml"
    p.write_text('[sweep]\nbase = "chain.toml"\n[set]\n"d1.F_max" = 300.0\n'
                 '[cases.low]\n[cases.high]\n"d1.F_max" = 2000.0\n')
    spec = sw.load_sweep(p)
    info = sw.inspect_base(spec)
    tasks = sw.make_tasks(spec, info, sw.expand_variants(spec, {}))
    assert [(t["case"], t["overrides"]["d1.F_max"]) for t in tasks] == [("low", 300.0),
                                                                       ("high", 2000.0)]
    out = sw.run_sweep(spec, tmp_path / "out", workers=1, progress=False)
    peaks = {r["case"]: r["metrics"]["peak_force.d1.F"] for r in out.records.values()}
    # 1 s = 20 lags: the drive reaches its saturated command to 2e-9.
    assert peaks["low"] == pytest.approx(300.0, rel=1e-3)
    assert peaks["high"] == pytest.approx(1000.0, rel=1e-3)
    rows = list(csv.DictReader(out.csv.open()))
    assert [r["case"] for r in rows] == ["low", "high"] and rows[0]["kind"] == "case"
    text = sw.summary(spec, out)
    assert "| case | max 3-D error / mm |" in text and "| high |" in text


def test_case_table_formats_the_budget_columns() -> None:
    recs = [{"id": "c00", "case": "none", "status": "ok",
             "metrics": {"max_error_3d": 2.16e-4, "rms_error_3d": 7.2e-5,
                         "steady_state_error": 9.5e-5, "residual_sway_deg": 0.0053,
                         "max_skew": 7.2e-5, "peak_force.controller.F_trolley": 1510.0,
                         "peak_force.controller.F_bridge_left": 2540.0}},
            {"id": "c01", "case": "broken", "status": "failed", "metrics": {}}]
    lines = case_table(recs).splitlines()
    assert lines[0].startswith("| case | max 3-D error / mm | RMS / mm |")
    assert lines[2] == "| none | 0.22 | 0.07 | 0.095 | 0.005 | 0.07 | 2.54 |"
    assert lines[3].startswith("| broken | failed |")


@pytest.mark.parametrize(("text", "key"), [
    ('[sweep]\nbase = "base.toml"\n[cases.a]\n"nodot" = 1.0\n', "cases.a.nodot"),
    ('[sweep]\nbase = "base.toml"\n[cases.a]\n"p.x" = [1, 2]\n', "cases.a.p.x"),
    ('[sweep]\nbase = "base.toml"\ncases = 3\n', "cases"),
])
def test_bad_cases_refused_naming_the_key(tmp_path: Path, text: str, key: str) -> None:
    (tmp_path / "base.toml").write_text("# placeholder\n")
    p = tmp_path / "s.toml"
    p.write_text(text)
    with pytest.raises(sw.SweepFileError) as exc:
        sw.load_sweep(p)
    assert key in str(exc.value)
