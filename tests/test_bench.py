"""The benchmark's machinery (cranefmu.tools.bench and its bench_* modules), checked for what
it counts, never for speed: FMI call timing through the master and the trivial stand-in FMUs of
the floor measurement."""

from __future__ import annotations

import io
from pathlib import Path

import pytest

from cranefmu.cosim.master import FmuSpec, System, read_model_description, simulate_system
from cranefmu.tools import bench
from cranefmu.tools.bench_systems import ships_compiled, trivial_system
from cranefmu.tools.bench_timing import CallTimes, timed_slave_factory

REPO = Path(__file__).resolve().parents[1]


def _chain(drive: Path, stop: float = 0.1) -> System:
    return System([FmuSpec("d1", drive, {"F_ref": 1000.0, "T_drive": 0.05}),
                   FmuSpec("d2", drive)],
                  connections=[("d1.F", "d2.F_ref")], auto_connect=False, step=0.01,
                  stop=stop)


def test_timed_slave_factory_counts_every_fmi_call_and_leaves_the_master_unchanged(
        fmu_paths: dict[str, Path]) -> None:
    from cranefmu.cosim import master

    system = _chain(fmu_paths["Drive"])
    original = master.Slave
    times = CallTimes()
    res = simulate_system(system, slave_factory=timed_slave_factory(times))
    assert master.Slave is original
    steps = 10
    acc = {k: v for k, v in times.acc.items()}
    assert acc[("d1", "doStep")][1] == steps and acc[("d2", "doStep")][1] == steps
    # d2 gets its input set once per step, plus the initial exchange (3 passes + exit).
    assert acc[("d2", "set")][1] == steps + 3 + 1
    assert ("d1", "set") not in acc or acc[("d1", "set")][1] == 0
    assert times.total() > 0.0
    # The timing wrappers do not change the results.
    assert res["d2.F"] == pytest.approx(simulate_system(system)["d2.F"], abs=0.0)


def test_trivial_fmus_declare_the_same_variables_and_do_nothing(
        tmp_path: Path, fmu_paths: dict[str, Path]) -> None:
    system = _chain(fmu_paths["Drive"])
    triv = trivial_system(system, tmp_path)
    orig = read_model_description(system.fmus[0].path)
    new = read_model_description(triv.fmus[0].path)
    assert new.modelName == "TrivialDrive"

    def sig(md) -> set[tuple[str, str]]:
        return {(v.name, v.causality) for v in md.modelVariables}
    assert sig(new) == sig(orig)
    res = simulate_system(triv)
    assert (res["d1.F"] == 0.0).all() and (res["d2.F"] == 0.0).all()  # no dynamics at all


@pytest.mark.slow
def test_bench_times_the_interpreted_build_and_each_fmu_against_its_floor(
        fmu_dir, interpreted_fmu_dir) -> None:
    from cranefmu.build import compile_support

    compiled = compile_support().enabled
    assert ships_compiled(fmu_dir / "CranePlant.fmu") == compiled
    assert not ships_compiled(interpreted_fmu_dir / "CranePlant.fmu")
    out = io.StringIO()
    fig = bench.bench(REPO / "sim_configs" / "reference_xyz.toml", [1e-3], 0.3, libcosim=False,
                sweep=False, monte_carlo=False, memory=False, fmu_dir=fmu_dir, out=out)
    text = out.getvalue()
    assert fig["compiled"] == compiled
    if compiled:
        cmp = fig["compare"]["the interpreted build of these sources"]
        assert cmp["rtf"] > 0 and cmp["rtf_this"] > 0
        assert "with the interpreted build of these sources: RTF" in text
    assert set(fig["floor"]["ratio"]) == {"trajectory", "plant", "controller"}
    assert all(r > 0 for r in fig["floor"]["ratio"].values())
