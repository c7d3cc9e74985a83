"""The master's hooks: observers see a run start, progress and finish without per-step calls;
a slave factory creates every instance; neither changes the results."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cranefmu.cosim.master import (
    CoSimulationError,
    FmuSpec,
    Observer,
    ProgressBar,
    Slave,
    System,
    simulate_system,
)
from cranefmu.cosim.observers import interactive


def _chain(drive: Path, **kw) -> System:
    return System([FmuSpec("d1", drive, {"F_ref": 1000.0, "T_drive": 0.05}),
                   FmuSpec("d2", drive)],
                  connections=[("d1.F", "d2.F_ref")], auto_connect=False, step=1e-3,
                  stop=1.0, **kw)


class Recorder(Observer):
    def __init__(self) -> None:
        self.events: list[tuple] = []

    def run_started(self, n_steps, meta) -> None:
        self.events.append(("started", n_steps, meta["step"]))

    def steps_done(self, steps, t) -> None:
        self.events.append(("steps", steps, t))

    def run_finished(self, status) -> None:
        self.events.append(("finished", status))


def test_an_observer_sees_start_about_200_progress_reports_and_the_end(
        fmu_paths: dict[str, Path]) -> None:
    rec = Recorder()
    res = simulate_system(_chain(fmu_paths["Drive"]), observers=[rec])
    started, *progress, finished = rec.events
    assert started == ("started", 1000, 1e-3)
    assert finished == ("finished", "ok")
    # Every 1000 // 200 = 5 steps, never per step; t is the time the FMUs reached.
    assert [s for _, s, _ in progress] == list(range(5, 1001, 5))
    assert all(t == pytest.approx(s * 1e-3, abs=1e-12) for _, s, t in progress)
    np.testing.assert_array_equal(res["d2.F"], simulate_system(_chain(fmu_paths["Drive"]))["d2.F"])


def test_an_observer_hears_of_a_failed_run(fmu_paths: dict[str, Path]) -> None:
    rec = Recorder()
    with pytest.raises(CoSimulationError):
        # Every doStep takes longer than 1 ps of wall time: the first step fails.
        simulate_system(_chain(fmu_paths["Drive"], step_timeout=1e-12), observers=[rec])
    assert rec.events[0][0] == "started" and rec.events[-1] == ("finished", "failed")


def test_the_slave_factory_creates_every_instance_and_changes_nothing(
        fmu_paths: dict[str, Path]) -> None:
    made: list[str] = []

    def factory(spec: FmuSpec, md, unzipdir: str) -> Slave:
        made.append(spec.name)
        return Slave(spec, md, unzipdir)

    system = _chain(fmu_paths["Drive"])
    res = simulate_system(system, slave_factory=factory)
    assert sorted(made) == ["d1", "d2"]
    np.testing.assert_array_equal(res["d2.F"], simulate_system(system)["d2.F"])


def test_the_progress_bar_is_an_observer_and_shows_only_on_a_terminal(
        fmu_paths: dict[str, Path], capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    bar = ProgressBar()
    simulate_system(_chain(fmu_paths["Drive"]), observers=[bar])
    assert "step" in capsys.readouterr().err  # tqdm drew it on stderr
    assert bar._bar is None  # closed at the end
    monkeypatch.setenv("CI", "1")
    assert not interactive()
    simulate_system(_chain(fmu_paths["Drive"]), progress=True)  # no terminal: no bar
    assert "step" not in capsys.readouterr().err
