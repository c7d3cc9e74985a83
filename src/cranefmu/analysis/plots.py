"""Plots of a crane co-simulation (PNG files, matplotlib's Agg canvas, no GUI).

Each figure is drawn only when its variables were recorded (found by name in any instance):
``path.png`` (load path vs reference, x-y and x-z planes), ``axes.png`` (reference and
actual per axis over time), ``errors.png`` (tracking errors), ``rope_angles.png``,
``forces.png`` (drive forces and the controller's parts u_pbc, u_id, u_ffc, u_ff, u_dc per
axis), ``rope_skew.png`` (rope length and bridge skew).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..cosim.results import Results
from .metrics import bridge_skew, motion_end_time

_PARTS = (("u_pbc", "feedback (PBC)"), ("u_id", "inverse dynamics"),
          ("u_ffc", "friction feedforward"), ("u_ff", "PBC feedforward"),
          ("u_dc", "disturbance compensation"))


def _col(r: Results, var: str) -> np.ndarray | None:
    name = r.column_of(var)
    return None if name is None else r[name]


def _save(fig: Figure, path: Path) -> Path:
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=110)
    return path


def _figure(rows: int, title: str, height: float = 2.6) -> tuple[Figure, list]:
    fig = Figure(figsize=(9.0, 1.2 + height * rows), layout="constrained")
    axes = [fig.add_subplot(rows, 1, i + 1) for i in range(rows)]
    fig.suptitle(title)
    return fig, axes


def _finish(ax, xlabel: str | None, ylabel: str) -> None:
    if xlabel:
        ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize=8)


def make_plots(results: Results, out_dir: Path | str, settle_time: float | None = None
               ) -> list[Path]:
    """Draw every figure whose variables are present into ``out_dir``; return the files.

    Args:
        results: Recorded results.
        out_dir: Folder for the PNG files.
        settle_time: s; when given, the metrics' steady window (end of the reference motion
            plus ``settle_time``, see :mod:`cranefmu.analysis.metrics`) is shaded in the error plot.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t = results.time
    written: list[Path] = []
    load = {a: _col(results, f"{a}_load") for a in "xyz"}
    ref = {a: _col(results, f"{a}_ref") for a in "xyz"}
    have_load = all(v is not None for v in load.values())
    have_ref = all(v is not None for v in ref.values())

    if have_load or have_ref:
        fig = Figure(figsize=(11.0, 4.8), layout="constrained")
        fig.suptitle("Load path")
        for i, (b, label) in enumerate((("y", "y (along the bridge)"),
                                        ("z", "z (up, 0 at the trolley)"))):
            ax = fig.add_subplot(1, 2, i + 1)
            # Reference dashed on top: with mm errors the two lines coincide.
            if have_load:
                ax.plot(load["x"], load[b], color="C0", lw=2.5, alpha=0.6, label="load (true)")
                ax.plot(load["x"][:1], load[b][:1], "o", color="C2", label="start")
                ax.plot(load["x"][-1:], load[b][-1:], "s", color="C3", label="end")
            if have_ref:
                ax.plot(ref["x"], ref[b], "--", color="k", lw=1.0, label="reference")
            ax.set_title(f"x-{b} plane")
            ax.set_aspect("equal", adjustable="datalim")
            _finish(ax, "x (along the runway) [m]", f"{label} [m]")
        written.append(_save(fig, out / "path.png"))

        fig, axes = _figure(3, "Load position: reference and actual")
        for ax, a in zip(axes, "xyz", strict=True):
            if load[a] is not None:
                ax.plot(t, load[a], color="C0", lw=2.5, alpha=0.6, label=f"{a}_load")
            if ref[a] is not None:
                ax.plot(t, ref[a], "--", color="k", lw=1.0, label=f"{a}_ref")
            _finish(ax, "time [s]" if a == "z" else None, f"{a} [m]")
        written.append(_save(fig, out / "axes.png"))

    if have_load and have_ref:
        fig, axes = _figure(2, "Tracking error of the load (true position − reference)")
        e = {a: (load[a] - ref[a]) * 1e3 for a in "xyz"}
        for a in "xyz":
            axes[0].plot(t, e[a], label=f"e_{a}")
        _finish(axes[0], None, "error [mm]")
        axes[1].plot(t, np.sqrt(e["x"] ** 2 + e["y"] ** 2 + e["z"] ** 2), color="C3",
                     label="|e| (3-D)")
        t_end = motion_end_time(results) if settle_time is not None else None
        if t_end is not None and t_end + settle_time < t[-1]:
            for ax in axes:
                ax.axvspan(t_end + settle_time, t[-1], color="C2", alpha=0.12,
                           label="steady window" if ax is axes[1] else None)
        _finish(axes[1], "time [s]", "error [mm]")
        written.append(_save(fig, out / "errors.png"))

    phi = {a: _col(results, f"phi_{a}") for a in "xy"}
    if any(v is not None for v in phi.values()):
        fig, axes = _figure(1, "Rope angles", height=3.2)
        for a, v in phi.items():
            if v is not None:
                axes[0].plot(t, np.degrees(v), label=f"phi_{a}")
        _finish(axes[0], "time [s]", "angle [deg]")
        written.append(_save(fig, out / "rope_angles.png"))

    force_axes = []
    for a, forces in (("x", ("F_bridge_right", "F_bridge_left")), ("y", ("F_trolley",))):
        cols = {f: _col(results, f) for f in forces}
        parts = {p: _col(results, f"{p}_{a}") for p, _ in _PARTS}
        if any(v is not None for v in (*cols.values(), *parts.values())):
            force_axes.append((a, cols, parts))
    drives = [c for c in results.columns if c.endswith(".F")]
    if force_axes or drives:
        # The paper's u_pbc (eq. 22-23, with sin of the measured angle) and its feedforward
        # u_ff cancel on the trajectory and can be tens of kN each; drawn on the same axes
        # as the drive forces they hide them. So each axis gets two panels: the applied
        # forces with the parts that add up to them (net feedback u_pbc + u_ff), and
        # u_pbc / u_ff on their own.
        colors = {"u_pbc": "C2", "u_id": "C3", "u_ffc": "C4", "u_ff": "C5", "u_dc": "C6",
                  "net": "C8"}
        rows = 2 * len(force_axes) + (1 if drives else 0)
        fig, axes = _figure(rows, "Drive forces and controller parts")
        for i, (a, cols, parts) in enumerate(force_axes):
            ax, ax_pbc = axes[2 * i], axes[2 * i + 1]
            for k, (f, v) in enumerate(cols.items()):
                if v is not None:
                    ax.plot(t, v * 1e-3, lw=1.8, color=f"C{k}", label=f)
            for p, desc in _PARTS:
                v = parts[p]
                if v is not None and p not in ("u_pbc", "u_ff"):
                    ax.plot(t, v * 1e-3, lw=0.9, color=colors[p], label=f"{p}_{a}: {desc}")
            if parts["u_pbc"] is not None and parts["u_ff"] is not None:
                ax.plot(t, (parts["u_pbc"] + parts["u_ff"]) * 1e-3, lw=0.9,
                        color=colors["net"], label=f"u_pbc_{a} + u_ff_{a}: net feedback")
            name = "bridge (x)" if a == "x" else "trolley (y)"
            ax.set_title(f"{name}: applied forces and their parts")
            _finish(ax, None, "force [kN]")
            for p, desc in _PARTS:
                v = parts[p]
                if v is not None and p in ("u_pbc", "u_ff"):
                    ax_pbc.plot(t, v * 1e-3, lw=0.9, color=colors[p], label=f"{p}_{a}: {desc}")
            ax_pbc.set_title(f"{name}: IDA-PBC law and its feedforward (cancel on the "
                             "trajectory)")
            _finish(ax_pbc, None, "force [kN]")
        if drives:
            ax = axes[-1]
            for c in drives:
                ax.plot(t, results[c] * 1e-3, label=c)
            ax.set_title("drive outputs")
            _finish(ax, None, "force [kN]")
        axes[-1].set_xlabel("time [s]")
        written.append(_save(fig, out / "forces.png"))

    l_rope = _col(results, "l_rope")
    skew, skew_source = bridge_skew(results)
    if l_rope is not None or skew is not None:
        fig, axes = _figure(2, "Rope length and bridge skew")
        if l_rope is not None:
            axes[0].plot(t, l_rope, label="l_rope")
            if ref["z"] is not None:
                axes[0].plot(t, -ref["z"], "--", color="0.4", label="−z_ref (rope length "
                             "at rest)")
        _finish(axes[0], None, "rope length [m]")
        if skew is not None:
            axes[1].plot(t, skew * 1e3, color="C1", lw=0.8, label=skew_source)
        _finish(axes[1], "time [s]", "skew [mm]")
        written.append(_save(fig, out / "rope_skew.png"))
    return written
