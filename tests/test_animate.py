"""The crane animation (cranefmu.analysis.animate): frame count and timing, the load drawn
where results.npz puts it (artist data and rendered pixels of the written GIF), the MP4 pipe
to ffmpeg, refusals, and the rendering speed of a 641-frame animation."""

from __future__ import annotations

import json
import os
import stat
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from matplotlib.colors import to_rgb
from PIL import Image

from cranefmu.analysis.animate import (
    LOAD_COLOR,
    AnimationError,
    CraneAnimation,
    auto_skew_factor,
    frame_times,
    write_animation,
)
from cranefmu.cosim.results import Results


@pytest.fixture(scope="module")
def results(short_reference_run: Path) -> Results:
    return Results.load(short_reference_run / "results.npz")


def _gif_frame(path: Path, k: int) -> np.ndarray:
    with Image.open(path) as im:
        im.seek(k)
        return np.asarray(im.convert("RGB")).astype(int)


def _pixel(ax, x: float, y: float, height: int) -> tuple[int, int]:
    """Row and column of data point (x, y) of ``ax`` in the rendered frame."""
    px, py = ax.transData.transform((x, y))
    return int(round(height - py)), int(round(px))


def _near(frame: np.ndarray, row: int, col: int, rgb: np.ndarray, radius: int = 2) -> bool:
    """Is a pixel within ``radius`` of (row, col) this colour (to 20/255 per channel)?"""
    patch = frame[row - radius:row + radius + 1, col - radius:col + radius + 1]
    return bool((np.abs(patch - rgb).max(axis=-1) <= 20).any())


def test_frame_times_follow_fps_and_speed() -> None:
    # Independent: t_i = i * speed / fps up to the end, both ends included when they fit.
    np.testing.assert_allclose(frame_times(0.0, 3.0, 20, 1.0), np.arange(61) * 0.05)
    np.testing.assert_allclose(frame_times(1.0, 3.0, 7, 0.9), 1.0 + np.arange(16) * 0.9 / 7)
    assert len(frame_times(0.0, 32.0, 20, 1.0)) == 641
    for bad in ({"fps": 0.0}, {"speed": -1.0}, {"fps": float("nan")}):
        with pytest.raises(AnimationError, match="fps" if "fps" in bad else "speed"):
            frame_times(0.0, 1.0, bad.get("fps", 20.0), bad.get("speed", 1.0))


def test_skew_factor_is_a_round_number_drawing_the_skew_at_most_half_a_metre() -> None:
    assert auto_skew_factor(7.24e-5) == 5000.0  # 0.36 m drawn
    assert auto_skew_factor(1e-4) == 5000.0
    assert auto_skew_factor(2.4e-4) == 2000.0
    assert auto_skew_factor(0.0) == 1.0 and auto_skew_factor(2.0) == 1.0


def test_gif_has_every_frame_and_draws_the_load_where_the_results_put_it(
        results: Results, tmp_path: Path) -> None:
    out = write_animation(results, tmp_path / "a.gif", fps=20, speed=1.0, progress=False)
    n = 121  # 6 s at 20 frames per second, t = 0 and t = 6 s included
    with Image.open(out) as im:
        assert im.n_frames == n
        durations = []
        for k in range(n):
            im.seek(k)
            durations.append(im.info["duration"])
    assert sum(durations) == pytest.approx(n * 50, abs=10)

    anim = CraneAnimation(results, fps=20, speed=1.0)
    w, h = anim.size
    k = 110  # t = 5.5 s: the load is moving up and along x and y
    i = int(np.flatnonzero(np.isclose(results.time, 5.5))[0])
    load = [results[f"plant.{a}_load"][i] for a in "xyz"]
    anim.render(k)
    assert anim.load_top.get_data() == ([load[0]], [load[1]])
    assert anim.load_side.get_data() == ([load[0]], [load[2]])
    assert f"t = {5.5:7.2f} s" in anim.readout.get_text()

    frame = _gif_frame(out, k)
    assert frame.shape == (h, w, 3)
    red = np.array(to_rgb(LOAD_COLOR)) * 255
    for ax, (x, y) in ((anim.ax_top, (load[0], load[1])), (anim.ax_side, (load[0], load[2]))):
        row, col = _pixel(ax, x, y, h)
        assert _near(frame, row, col, red), (ax.get_title(), row, col)
    # Where the load was at t = 4 s (frame 80), frame 110 shows no load marker.
    j = int(np.flatnonzero(np.isclose(results.time, 4.0))[0])
    x0, y0 = results["plant.x_load"][j], results["plant.y_load"][j]
    row, col = _pixel(anim.ax_top, x0, y0, h)
    assert np.hypot(*np.subtract(_pixel(anim.ax_top, load[0], load[1], h), (row, col))) > 10
    assert not _near(frame, row, col, red)


def test_mp4_frames_are_piped_to_ffmpeg(results: Results, tmp_path: Path,
                                        monkeypatch: pytest.MonkeyPatch) -> None:
    # A stand-in ffmpeg on PATH records its arguments and the bytes it was sent.
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    fake = bin_dir / "ffmpeg"
    fake.write_text(f"#!{sys.executable}\n"
                    "import json, sys\n"
                    "n = len(sys.stdin.buffer.read())\n"
                    "open(sys.argv[-1], 'w').write(json.dumps({'argv': sys.argv, 'n': n}))\n")
    fake.chmod(fake.stat().st_mode | stat.S_IEXEC)
    monkeypatch.setenv("PATH", f"{bin_dir}{os.pathsep}{os.environ['PATH']}")
    out = write_animation(results, tmp_path / "a.mp4", fps=10, speed=2.0, progress=False)
    rec = json.loads(out.read_text())
    anim = CraneAnimation(results, fps=10, speed=2.0)
    w, h = anim.size
    assert rec["n"] == 31 * w * h * 4  # floor(6 s * 10 / 2) + 1 frames of RGBA
    argv = rec["argv"]
    assert argv[argv.index("-s") + 1] == f"{w}x{h}" and argv[argv.index("-r") + 1] == "10"
    assert not list(tmp_path.glob("*.part*"))


def test_refusals_name_the_option(results: Results, tmp_path: Path,
                                  monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PATH", str(tmp_path))  # no ffmpeg here
    with pytest.raises(AnimationError, match="ffmpeg"):
        write_animation(results, tmp_path / "a.mp4", progress=False)
    with pytest.raises(AnimationError, match=r"\.avi"):
        write_animation(results, tmp_path / "a.avi", progress=False)
    with pytest.raises(AnimationError, match="skew-factor"):
        CraneAnimation(results, skew_factor=-1.0)
    no_load = Results(results.time, ["plant.y_trolley"], results["plant.y_trolley"][:, None])
    with pytest.raises(AnimationError, match="x_load"):
        CraneAnimation(no_load)
    assert not list(tmp_path.glob("a.*"))


@pytest.mark.slow
def test_641_frames_render_in_well_under_a_minute(results: Results, tmp_path: Path) -> None:
    # As many frames as a 32 s run at 20 fps (the 6 s run slowed down to 6/32 speed).
    t = time.perf_counter()
    out = write_animation(results, tmp_path / "a.gif", fps=20, speed=6.0 / 32.0,
                          progress=False)
    elapsed = time.perf_counter() - t
    with Image.open(out) as im:
        assert im.n_frames == 641
    assert elapsed < 60.0, f"{elapsed:.1f} s"
