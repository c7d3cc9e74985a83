"""What a sweep writes: the table (one row per variant), the plots and the summary."""

from __future__ import annotations

import csv
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .mapping import BaseInfo
from .spec import DERIVED_VARIABLES, SweepSpec


@dataclass
class SweepOutcome:
    """What :func:`~cranefmu.sweep.runner.run_sweep` did.

    Attributes:
        out_dir: The output folder.
        records: id -> record of every variant of the sweep (finished before or now).
        ran: Ids run by this call.
        skipped: Ids skipped because ``--resume`` found them finished.
        csv: Path of the table.
        plots: Paths of the plots written.
        report: Path of ``report.html`` (:func:`cranefmu.analysis.report.write_sweep_report`).
    """

    out_dir: Path
    records: dict[str, dict[str, Any]]
    ran: list[str]
    skipped: list[str]
    csv: Path
    plots: list[Path]
    report: Path | None = None


def write_table(records: Iterable[Mapping[str, Any]], variables: Sequence[str],
                path: Path) -> Path:
    """CSV with one row per variant: id, kind, varied values, metrics, status, error, wall
    and CPU time (s)."""
    records = list(records)
    metric_names: list[str] = []
    for r in records:
        for m in r.get("metrics", {}):
            if m not in metric_names:
                metric_names.append(m)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["variant", "kind", *variables, *metric_names, "status", "error", "wall_s",
                    "cpu_s"])
        for r in records:
            vals, mets = r.get("values", {}), r.get("metrics", {})
            w.writerow([r["id"], r.get("kind", ""),
                        *(_fmt(vals.get(v)) for v in variables),
                        *(_fmt(mets.get(m)) for m in metric_names),
                        r["status"], r.get("error", ""), _fmt(r.get("wall_s")),
                        _fmt(r.get("cpu_s"))])
    return path


def _fmt(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _metric_values(records: Iterable[Mapping[str, Any]], metric: str,
                   kinds: Iterable[str]) -> np.ndarray:
    kinds = set(kinds)
    return np.array([float(r["metrics"][metric]) for r in records
                     if r.get("kind") in kinds and r["status"] == "ok"
                     and metric in r.get("metrics", {})])


def write_plots(spec: SweepSpec, records: Sequence[Mapping[str, Any]], out_dir: Path,
                units: Mapping[str, str] | None = None) -> list[Path]:
    """Heat map of the metric over the two heat-map grid variables (worst case over all other
    variables; failed variants marked) and a histogram over the Monte Carlo samples.

    Args:
        spec: The sweep.
        records: Result records (:func:`~cranefmu.sweep.runner.run_variant`).
        out_dir: Folder of the PNG files.
        units: Variable -> unit for the axis labels.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out: list[Path] = []
    metric = spec.metric
    if spec.heatmap:
        a, b = spec.heatmap
        va = dict(spec.grid)[a]
        vb = dict(spec.grid)[b]
        z = np.full((len(vb), len(va)), np.nan)
        for r in records:
            if r.get("kind") not in ("grid", "product") or r["status"] != "ok":
                continue
            m = r.get("metrics", {}).get(metric)
            if m is None:
                continue
            i = int(np.argmin(np.abs(np.asarray(vb) - r["values"][b])))
            j = int(np.argmin(np.abs(np.asarray(va) - r["values"][a])))
            z[i, j] = m if np.isnan(z[i, j]) else max(z[i, j], m)
        fig, ax = plt.subplots(figsize=(6, 4.5), layout="constrained")
        im = ax.imshow(z, origin="lower", aspect="auto", cmap="viridis")
        ax.set_xticks(range(len(va)), [f"{v:g}" for v in va])
        ax.set_yticks(range(len(vb)), [f"{v:g}" for v in vb])
        ax.set_xlabel(_label(a, units))
        ax.set_ylabel(_label(b, units))
        for i in range(len(vb)):
            for j in range(len(va)):
                ax.text(j, i, "failed" if np.isnan(z[i, j]) else f"{z[i, j]:.3g}",
                        ha="center", va="center", color="w", fontsize=7)
        fig.colorbar(im, ax=ax, label=_metric_label(metric))
        ax.set_title(f"{metric} over {a} × {b}")
        p = out_dir / f"heatmap_{metric}.png"
        fig.savefig(p, dpi=120)
        plt.close(fig)
        out.append(p)
    vals = _metric_values(records, metric, ("random", "product"))
    if vals.size:
        fig, ax = plt.subplots(figsize=(6, 4), layout="constrained")
        ax.hist(vals, bins=max(5, min(30, vals.size // 2)), color="C0", alpha=0.8)
        p95 = float(np.percentile(vals, 95))
        ax.axvline(p95, color="C3", ls="--", label=f"95th percentile {p95:.3g}")
        ax.set_xlabel(_metric_label(metric))
        ax.set_ylabel("samples")
        n_fail = sum(1 for r in records
                     if r.get("kind") in ("random", "product") and r["status"] != "ok")
        ax.set_title(f"{metric}: {vals.size} Monte Carlo samples ({n_fail} failed)")
        ax.legend()
        p = out_dir / f"histogram_{metric}.png"
        fig.savefig(p, dpi=120)
        plt.close(fig)
        out.append(p)
    return out


def _label(name: str, units: Mapping[str, str] | None = None) -> str:
    unit = DERIVED_VARIABLES.get(name) or (units or {}).get(name)
    return f"{name} [{unit}]" if unit else name


def _metric_label(metric: str) -> str:
    """Metric name with its unit (cranefmu.analysis.metrics: errors and skew in m, forces in N)."""
    unit = ("deg" if metric.endswith("_deg") else "N" if metric.startswith("peak_force")
            else "m" if "error" in metric or "skew" in metric else "")
    return f"{metric} [{unit}]" if unit else metric


def variable_units(info: BaseInfo, names: Iterable[str]) -> dict[str, str]:
    """Unit of every variable (derived ones: :data:`DERIVED_VARIABLES`)."""
    out = {}
    for n in names:
        inst, _, par = n.partition(".")
        out[n] = DERIVED_VARIABLES.get(n) or info.units.get(inst, {}).get(par, "")
    return out


def summary(spec: SweepSpec, outcome: SweepOutcome) -> str:
    """A few lines: counts, and percentiles of the sweep's metric."""
    recs = list(outcome.records.values())
    n_ok = sum(1 for r in recs if r["status"] == "ok")
    lines = [f"{len(recs)} variants ({n_ok} ok, {len(recs) - n_ok} failed); ran "
             f"{len(outcome.ran)}, skipped {len(outcome.skipped)} finished"]
    for label, kinds in (("grid", ("grid",)), ("Monte Carlo", ("random", "product")),
                         ("all", ("grid", "random", "product"))):
        v = _metric_values(recs, spec.metric, kinds)
        if v.size:
            lines.append(f"{spec.metric} over {label} ({v.size} ok): median "
                         f"{np.median(v):.4g}, 95th percentile {np.percentile(v, 95):.4g}, "
                         f"max {v.max():.4g}")
    lines.append(f"table: {outcome.csv}")
    lines += [f"plot: {p}" for p in outcome.plots]
    if outcome.report is not None:
        lines.append(f"report: {outcome.report}")
    return "\n".join(lines)
