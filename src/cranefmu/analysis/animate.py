"""Animation of a crane run from its ``results.npz`` (``cranefmu animate``).

Two views, side by side, x (along the runway) horizontal in both:

* from above (x-y): the runway rails at ``y = ±l_bridge/2``, the bridge, the trolley, the
  rope's horizontal projection, the load, the reference path and the load's trace;
* from the side (x-z, z up, 0 at the rope's suspension point): the runway beam, the
  trolley, the rope, the load, the reference path and the trace.

The bridge skew ``s = x_bridge_left − x_bridge_right`` (from
:func:`cranefmu.analysis.metrics.bridge_skew`) is millimetres and invisible at scale, so
the bridge is drawn through the trolley with its skew multiplied by a factor ``k`` stated
in the view's title: ``x(y) = x_trolley + k s (y − y_trolley) / l_bridge``. Trolley, rope
and load are drawn at their true positions. A readout shows the time and the 3-D tracking
error ``|p_load − p_ref|`` (mm).

Frame ``i`` shows simulated time ``t_i = t_0 + i · speed / fps`` (``i = 0 … N−1``,
``N = floor((t_end − t_0) · fps / speed) + 1``), using the last recorded sample at or
before ``t_i``. Frames are drawn by blitting: the static figure is rendered once and each
frame restores it and redraws only the moving artists. GIF frames are quantised to one
fixed palette (taken from the first frame) and streamed to the file, so memory does not
grow with the run; MP4 frames are piped raw to ``ffmpeg`` when it is on ``PATH``.
"""

from __future__ import annotations

import math
import shutil
import struct
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ..cosim.observers import interactive
from ..cosim.results import Results
from ..runtime.errors import CraneError
from .metrics import bridge_skew

#: Colours of the moving parts (the load's is looked for in rendered frames by the tests).
LOAD_COLOR = "#d62728"
TRACE_COLOR = "#1f77b4"
TROLLEY_COLOR = "#ff7f0e"
BRIDGE_COLOR = "#404040"
REF_COLOR = "#000000"
#: Drawn bridge skew at most this many metres when the factor is chosen automatically.
_SKEW_DRAWN_MAX = 0.5
#: GIF palette index of "unchanged since the previous frame".
_GIF_TRANSPARENT = 255


class AnimationError(CraneError):
    """The animation cannot be made (missing variables, bad option, no ffmpeg)."""


@dataclass(frozen=True)
class CraneGeometry:
    """Dimensions of the drawn crane (m): bridge span, runway ends, longest rope."""

    l_bridge: float
    x_min: float
    x_max: float
    l_rope_max: float


def crane_geometry(results: Results) -> CraneGeometry:
    """Geometry of the plant that produced ``results``: the parameters the run set on the
    instance recording ``x_load`` (``meta["fmus"]``), else the defaults of
    :data:`cranefmu.runtime.plant.PLANT_PARAMS`."""
    from ..runtime.plant import PLANT_PARAMS

    values = {p.name: float(p.default) for p in PLANT_PARAMS}
    col = results.column_of("x_load")
    inst = col.split(".", 1)[0] if col else None
    for f in results.meta.get("fmus", []):
        if f.get("name") == inst:
            for k, v in f.get("parameters", {}).items():
                if k in values and isinstance(v, (int, float)):
                    values[k] = float(v)
    return CraneGeometry(values["l_bridge"], values["x_min"], values["x_max"],
                         values["l_rope_max"])


def frame_times(t0: float, t1: float, fps: float, speed: float) -> np.ndarray:
    """Simulated times of the frames (s), module docstring."""
    if not (math.isfinite(fps) and fps > 0):
        raise AnimationError(f"--fps = {fps!r}: must be a number > 0 (frames per second)")
    if not (math.isfinite(speed) and speed > 0):
        raise AnimationError(f"--speed = {speed!r}: must be a number > 0 (simulated "
                             "seconds per second of animation)")
    dt = speed / fps
    n = int(math.floor((t1 - t0) / dt + 1e-9)) + 1
    return t0 + dt * np.arange(max(n, 1))


def auto_skew_factor(max_skew: float) -> float:
    """Largest of 1, 2, 5 × 10^n that draws ``max_skew`` (m) as at most 0.5 m; at least 1."""
    if not (max_skew > 0 and math.isfinite(max_skew)):
        return 1.0
    target = _SKEW_DRAWN_MAX / max_skew
    if target <= 1.0:
        return 1.0
    decade = 10.0 ** math.floor(math.log10(target))
    return max(m * decade for m in (1.0, 2.0, 5.0) if m * decade <= target * (1 + 1e-12))


def _column(results: Results, var: str, required: bool = True) -> np.ndarray | None:
    name = results.column_of(var)
    if name is None and required:
        raise AnimationError(f"results have no column of '{var}' (needed for the animation); "
                             f"columns: {', '.join(results.columns)}")
    return None if name is None else results[name]


class CraneAnimation:
    """The figure and its moving artists for one run.

    Args:
        results: Recorded results with ``x_load, y_load, z_load`` and ``y_trolley`` (plus
            ``x_trolley`` or ``x_bridge_right``/``x_bridge_left``; reference ``x_ref,
            y_ref, z_ref`` and skew when recorded).
        fps: Frames per second of the animation.
        speed: Simulated seconds per second of animation.
        skew_factor: Factor on the drawn bridge skew; None chooses it
            (:func:`auto_skew_factor`).
        dpi: Pixels per inch of the 10 × 5 in figure.

    Attributes:
        times: Frame times (s); ``len(times)`` frames.
        index: Per frame, the row of ``results`` drawn.
        skew_factor: The factor used.
        ax_top, ax_side: The two views.
        load_top, load_side: The load markers (``Line2D`` of one point).
    """

    def __init__(self, results: Results, *, fps: float = 20.0, speed: float = 1.0,
                 skew_factor: float | None = None, dpi: float = 72.0) -> None:
        if len(results) == 0:
            raise AnimationError("results are empty: nothing to animate")
        if skew_factor is not None and not (math.isfinite(skew_factor) and skew_factor > 0):
            raise AnimationError(f"--skew-factor = {skew_factor!r}: must be a number > 0")
        t = results.time
        self.results = results
        self.fps = float(fps)
        self.times = frame_times(float(t[0]), float(t[-1]), fps, speed)
        self.index = np.clip(np.searchsorted(t, self.times + 1e-9, side="right") - 1,
                             0, len(t) - 1)
        self.geometry = geo = crane_geometry(results)
        self.load = np.column_stack([_column(results, f"{a}_load") for a in "xyz"])
        refs = [_column(results, f"{a}_ref", required=False) for a in "xyz"]
        self.ref = None if any(r is None for r in refs) else np.column_stack(refs)
        self.y_trolley = _column(results, "y_trolley")
        x_tr = _column(results, "x_trolley", required=False)
        skew, self.skew_source = bridge_skew(results)
        if x_tr is None:
            xr, xl = _column(results, "x_bridge_right"), _column(results, "x_bridge_left")
            x_tr = xr + (xl - xr) * (0.5 + self.y_trolley / geo.l_bridge)
        self.x_trolley = x_tr
        self.skew = np.zeros(len(t)) if skew is None else skew
        self.skew_factor = (auto_skew_factor(float(np.nanmax(np.abs(self.skew))))
                            if skew_factor is None else float(skew_factor))
        self._build(dpi)

    # -- figure ---------------------------------------------------------------------------

    def _build(self, dpi: float) -> None:
        geo = self.geometry
        fig = Figure(figsize=(10.0, 5.0), dpi=dpi)
        self.canvas = FigureCanvasAgg(fig)
        self.fig = fig
        ax_top = fig.add_axes((0.06, 0.1, 0.42, 0.72))
        ax_side = fig.add_axes((0.56, 0.1, 0.42, 0.72))
        self.ax_top, self.ax_side = ax_top, ax_side
        half = 0.5 * geo.l_bridge
        xs = [self.load[:, 0], self.x_trolley]
        if self.ref is not None:
            xs.append(self.ref[:, 0])
        lo = min(float(np.nanmin(x)) for x in xs)
        hi = max(float(np.nanmax(x)) for x in xs)
        margin = 0.3 * geo.l_bridge
        x_lo = max(lo - margin, geo.x_min - 0.5)
        x_hi = min(hi + margin, geo.x_max + 0.5)
        for ax in (ax_top, ax_side):
            ax.set_xlim(x_lo, x_hi)
            ax.set_xlabel("x along the runway [m]")
            ax.grid(True, alpha=0.25)
        ax_top.set_ylim(-half - 0.8, half + 0.8)
        ax_top.set_aspect("equal", adjustable="box")
        ax_top.set_ylabel("y along the bridge [m]")
        ax_top.set_title(f"from above (bridge skew drawn ×{self.skew_factor:g})", fontsize=10)
        z_low = min(-geo.l_rope_max, float(np.nanmin(self.load[:, 2]))) - 0.4
        ax_side.set_ylim(z_low, 0.9)
        ax_side.set_aspect("equal", adjustable="box")
        ax_side.set_ylabel("z up [m]")
        ax_side.set_title("from the side", fontsize=10)

        # Static layer: runway, its end buffers, the reference path.
        for y in (-half, half):
            ax_top.plot([geo.x_min, geo.x_max], [y, y], color="0.55", lw=3.0,
                        solid_capstyle="butt")
        ax_side.plot([geo.x_min, geo.x_max], [0.0, 0.0], color="0.55", lw=3.0)
        for xb in (geo.x_min, geo.x_max):
            ax_top.plot([xb, xb], [-half - 0.4, half + 0.4], color="0.3", lw=4.0)
            ax_side.plot([xb, xb], [-0.3, 0.3], color="0.3", lw=4.0)
        if self.ref is not None:
            ax_top.plot(self.ref[:, 0], self.ref[:, 1], "--", color=REF_COLOR, lw=0.9)
            ax_side.plot(self.ref[:, 0], self.ref[:, 2], "--", color=REF_COLOR, lw=0.9)
        handles = [Line2D([], [], ls="--", color=REF_COLOR, lw=0.9, label="reference"),
                   Line2D([], [], color=TRACE_COLOR, lw=2.4, alpha=0.55, label="load trace"),
                   Line2D([], [], marker="o", ls="", color=LOAD_COLOR, label="load"),
                   Line2D([], [], marker="s", ls="", color=TROLLEY_COLOR, mfc="none", mew=2.0,
                          label="trolley"),
                   Line2D([], [], color=BRIDGE_COLOR, lw=3, label="bridge")]
        fig.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, 0.93), ncol=5,
                   fontsize=8, frameon=False)

        def moving(ax, *args, **kw) -> Line2D:
            (line,) = ax.plot(*args, animated=True, **kw)
            return line

        self.bridge = moving(ax_top, [], [], color=BRIDGE_COLOR, lw=3.0)
        self.trace_top = moving(ax_top, [], [], color=TRACE_COLOR, lw=2.4, alpha=0.55)
        self.trace_side = moving(ax_side, [], [], color=TRACE_COLOR, lw=2.4, alpha=0.55)
        self.rope_top = moving(ax_top, [], [], color="0.2", lw=1.0)
        self.rope_side = moving(ax_side, [], [], color="0.2", lw=1.0)
        self.trolley_top = moving(ax_top, [], [], "s", color=TROLLEY_COLOR, ms=11, mfc="none",
                                  mew=2.0)
        self.trolley_side = moving(ax_side, [], [], "s", color=TROLLEY_COLOR, ms=11, mfc="none",
                                   mew=2.0)
        self.ref_top = moving(ax_top, [], [], "x", color=REF_COLOR, ms=6)
        self.ref_side = moving(ax_side, [], [], "x", color=REF_COLOR, ms=6)
        self.load_top = moving(ax_top, [], [], "o", color=LOAD_COLOR, ms=7, mec=LOAD_COLOR)
        self.load_side = moving(ax_side, [], [], "o", color=LOAD_COLOR, ms=7,
                                mec=LOAD_COLOR)
        self.readout = fig.text(0.01, 0.975, "", fontsize=10, family="monospace",
                                va="top", animated=True)
        self._artists = [self.bridge, self.trace_top, self.trace_side, self.rope_top,
                         self.rope_side, self.trolley_top, self.trolley_side, self.ref_top,
                         self.ref_side, self.load_top, self.load_side]
        # The traces join the load at the frame times only: at most one point per frame.
        self._trace = self.load[self.index]
        self.canvas.draw()
        self._background = self.canvas.copy_from_bbox(fig.bbox)

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return len(self.times)

    @property
    def size(self) -> tuple[int, int]:
        """Frame width and height in pixels."""
        w, h = self.canvas.get_width_height()
        return int(w), int(h)

    def update(self, k: int) -> None:
        """Set every moving artist to frame ``k``."""
        i = int(self.index[k])
        geo = self.geometry
        xl, yl, zl = self.load[i]
        xt, yt = float(self.x_trolley[i]), float(self.y_trolley[i])
        half = 0.5 * geo.l_bridge
        s = self.skew_factor * float(self.skew[i]) / geo.l_bridge
        self.bridge.set_data([xt + s * (-half - yt), xt + s * (half - yt)], [-half, half])
        self.trace_top.set_data(self._trace[:k + 1, 0], self._trace[:k + 1, 1])
        self.trace_side.set_data(self._trace[:k + 1, 0], self._trace[:k + 1, 2])
        self.rope_top.set_data([xt, xl], [yt, yl])
        self.rope_side.set_data([xt, xl], [0.0, zl])
        self.trolley_top.set_data([xt], [yt])
        self.trolley_side.set_data([xt], [0.0])
        self.load_top.set_data([xl], [yl])
        self.load_side.set_data([xl], [zl])
        text = f"t = {self.results.time[i]:7.2f} s"
        if self.ref is not None:
            xr, yr, zr = self.ref[i]
            self.ref_top.set_data([xr], [yr])
            self.ref_side.set_data([xr], [zr])
            e = (self.load[i] - self.ref[i]) * 1e3
            text += f"   tracking error |e| = {float(np.sqrt(e @ e)):.3f} mm"
        self.readout.set_text(text)

    def render(self, k: int) -> np.ndarray:
        """Frame ``k`` as an RGBA array ``(height, width, 4)`` (a view of the canvas buffer,
        valid until the next call)."""
        self.update(k)
        self.canvas.restore_region(self._background)
        for a in self._artists:
            a.axes.draw_artist(a)
        self.fig.draw_artist(self.readout)
        return np.asarray(self.canvas.buffer_rgba())

    def frames(self) -> Iterator[np.ndarray]:
        """Every frame in order (RGBA arrays as :meth:`render`)."""
        for k in range(self.n_frames):
            yield self.render(k)


# -- writers ----------------------------------------------------------------------------------


def _gif_durations(n: int, fps: float) -> list[int]:
    """Frame durations in ms on GIF's 10 ms grid, rounding errors not accumulating."""
    ends = [int(round((k + 1) * 100.0 / fps)) * 10 for k in range(n)]
    return [max(10, e - b) for b, e in zip([0, *ends[:-1]], ends, strict=True)]


def _write_gif(anim: CraneAnimation, fh: BinaryIO, frames: Iterator[np.ndarray]) -> None:
    from PIL import GifImagePlugin, Image

    w, h = anim.size
    durations = _gif_durations(anim.n_frames, anim.fps)
    palette_img: Image.Image | None = None
    n_colors = 0
    prev: np.ndarray | None = None
    for k, rgba in enumerate(frames):
        img = Image.fromarray(np.ascontiguousarray(rgba[..., :3]))
        if palette_img is None:
            # One palette for every frame, from the first one (it shows every colour: the
            # legend carries the moving parts' colours). Index 255 is kept free for
            # "unchanged" (transparent) pixels; the table is padded with copies of its last
            # colour, so an index the quantiser picks there is that colour.
            first = img.quantize(colors=_GIF_TRANSPARENT, method=Image.Quantize.MEDIANCUT,
                                 dither=Image.Dither.NONE)
            pal = list(first.getpalette() or [0, 0, 0])
            n_colors = len(pal) // 3
            pal += pal[-3:] * (256 - n_colors)
            palette_img = Image.new("P", (1, 1))
            palette_img.putpalette(pal)
            fh.write(b"GIF89a" + struct.pack("<HHBBB", w, h, 0xF7, 0, 0) + bytes(pal))
            fh.write(b"!\xff\x0bNETSCAPE2.0\x03\x01" + struct.pack("<H", 0) + b"\0")
        frame = img.quantize(palette=palette_img, dither=Image.Dither.NONE)
        idx = np.asarray(frame).copy()
        idx[idx >= n_colors] = n_colors - 1
        if prev is None:
            box, part = (0, 0, w, h), idx
        else:
            # Only the rectangle that changed is stored; inside it the unchanged pixels are
            # transparent (the previous frame shows through), which compresses well.
            changed = idx != prev
            rows = np.flatnonzero(changed.any(axis=1))
            cols = np.flatnonzero(changed.any(axis=0))
            if len(rows):
                box = (int(cols[0]), int(rows[0]), int(cols[-1]) + 1, int(rows[-1]) + 1)
            else:
                box = (0, 0, 1, 1)
            part = np.where(changed, idx, _GIF_TRANSPARENT)[box[1]:box[3], box[0]:box[2]]
        prev = idx
        out = Image.frombytes("P", (part.shape[1], part.shape[0]),
                              np.ascontiguousarray(part, dtype=np.uint8).tobytes())
        out.putpalette(palette_img.getpalette() or [])
        params = {"duration": durations[k]}
        if k:
            params["transparency"] = _GIF_TRANSPARENT
        for chunk in GifImagePlugin.getdata(out, offset=box[:2], **params):
            fh.write(chunk)
    fh.write(b";")


def _write_mp4(anim: CraneAnimation, out: Path, frames: Iterator[np.ndarray],
               ffmpeg: str) -> None:
    w, h = anim.size
    cmd = [ffmpeg, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgba",
           "-s", f"{w}x{h}", "-r", f"{anim.fps:g}", "-i", "-", "-an", "-vcodec", "libx264",
           "-pix_fmt", "yuv420p", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", str(out)]
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdin is not None
    try:
        for rgba in frames:
            proc.stdin.write(memoryview(np.ascontiguousarray(rgba)).cast("B"))
    except BrokenPipeError:
        pass
    finally:
        proc.stdin.close()
        err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
        rc = proc.wait()
    if rc != 0:
        raise AnimationError(f"ffmpeg failed (exit {rc}) writing {out}: {err.strip()}")


def _progress(frames: Iterator[np.ndarray], total: int, enabled: bool) -> Iterator[np.ndarray]:
    from tqdm import tqdm

    with tqdm(frames, total=total, unit="frame", desc="animate",
              disable=not (enabled and interactive()),
              leave=False, file=sys.stderr) as bar:
        yield from bar


def default_output(results_dir: Path) -> Path:
    """``animation.mp4`` in the results folder when ffmpeg is on PATH, else ``.gif``."""
    return results_dir / ("animation.mp4" if shutil.which("ffmpeg") else "animation.gif")


def write_animation(results: Results, out: Path | str, *, fps: float = 20.0,
                    speed: float = 1.0, skew_factor: float | None = None, dpi: float = 72.0,
                    progress: bool = True) -> Path:
    """Render the animation of ``results`` into ``out`` (``.gif`` or ``.mp4``).

    Args:
        results: Recorded results (:class:`CraneAnimation` lists what it needs).
        out: Output file; its suffix picks the format (MP4 needs ``ffmpeg`` on PATH).
        fps: Frames per second.
        speed: Simulated seconds per second of animation.
        skew_factor: Factor on the drawn bridge skew (None: automatic).
        dpi: Pixels per inch of the 10 × 5 in figure.
        progress: tqdm bar on a terminal (never under CI or in a pipe).

    Raises:
        AnimationError: Missing variables, bad option, unknown suffix, no ffmpeg for MP4.
    """
    out = Path(out)
    suffix = out.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise AnimationError(f"--out {out}: unknown format '{suffix}'; allowed .gif, .mp4")
    ffmpeg = shutil.which("ffmpeg")
    if suffix == ".mp4" and ffmpeg is None:
        raise AnimationError(f"--out {out}: MP4 needs ffmpeg on PATH (not found); "
                             "write a .gif instead")
    anim = CraneAnimation(results, fps=fps, speed=speed, skew_factor=skew_factor, dpi=dpi)
    out.parent.mkdir(parents=True, exist_ok=True)
    frames = _progress(anim.frames(), anim.n_frames, progress)
    # Written under a temporary name (same suffix, for ffmpeg): an interrupted render
    # never leaves a truncated file under the final name.
    tmp = out.with_name(f"{out.stem}.part{suffix}")
    try:
        if suffix == ".gif":
            with open(tmp, "wb") as fh:
                _write_gif(anim, fh, frames)
        else:
            assert ffmpeg is not None
            _write_mp4(anim, tmp, frames, ffmpeg)
        tmp.replace(out)
    finally:
        tmp.unlink(missing_ok=True)
    return out
