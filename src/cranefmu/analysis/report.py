"""One-file HTML reports of a run (``cranefmu run``) and of a sweep (``cranefmu sweep``).

The page is self-contained: CSS inline, every figure embedded as a base64 PNG ``data:``
URI, no script, nothing loaded from the network; the only links are relative ones to files
next to it (the animation, the CSV table). Every text that comes from a config, an FMU or
an error message goes through :func:`html.escape`. Metric cells carry the exact SI value
in ``data-value`` (``repr`` of the float) next to the rounded, scaled display value.

Run report (``report.html`` in the results folder): scenario (config, description,
status), FMUs (instance, model, GUID, FMI version, generation tool, from each FMU's
modelDescription.xml; the GUID recorded at run time is compared with the file's), stepping
(algorithm, order, step, start, stop, decimation, connections), the metrics against the
config's limits (:func:`cranefmu.analysis.metrics.check_limits`), ``error.json`` when the
run stopped early, a link to ``animation.gif`` / ``animation.mp4`` when there is one, and
the figures of ``plots/`` (plots, metrics and animations older than ``results.npz`` are
left out: they are an earlier run's). The scenario facts it needs beyond the results folder
(description, limits, config) are kept in ``report.json`` next to it, so
:func:`refresh_run_report` can write it again, e.g. after ``cranefmu animate``.

Sweep report (``report.html`` in the sweep folder): counts and percentiles, one row per
variant (varied values, metrics, status, limits met, error), the failed variants with
their errors, and the heat map and histogram.
"""

from __future__ import annotations

import base64
import html
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from ..cosim.results import Results
from ..cosim.scenario import LOWER_BOUNDS, METRIC_NAMES
from .metrics import check_limits, compute_metrics

REPORT_HTML = "report.html"
#: What a run report was written from (scenario facts not in the results folder).
REPORT_INPUTS = "report.json"
#: Animation files a run report links to, first found wins.
ANIMATION_FILES = ("animation.mp4", "animation.gif")
#: Captions of the figures of :func:`cranefmu.analysis.plots.make_plots`.
FIGURE_CAPTIONS = {
    "path.png": "Load path and reference (x-y and x-z planes)",
    "axes.png": "Load position per axis: reference and actual",
    "errors.png": "Tracking error of the load (steady window shaded)",
    "forces.png": "Drive forces and the controller's parts",
    "rope_angles.png": "Rope angles",
    "rope_skew.png": "Rope length and bridge skew",
}
#: Display unit and factor from SI, by SI unit.
_DISPLAY = {"m": ("mm", 1e3), "N": ("kN", 1e-3), "deg": ("deg", 1.0), "s": ("s", 1.0),
            "1": ("", 1.0)}

_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:2em auto;
max-width:1100px;padding:0 1em;color:#222;line-height:1.4}
h1{font-size:1.6em;margin-bottom:.2em}h2{font-size:1.25em;margin-top:1.6em;
border-bottom:1px solid #ccc}
table{border-collapse:collapse;margin:.5em 0;font-size:.9em}
th,td{border:1px solid #ccc;padding:.25em .6em;text-align:left;vertical-align:top}
th{background:#f2f2f2}td.num{text-align:right;font-variant-numeric:tabular-nums}
.pass{color:#1a7f37;font-weight:600}.fail{color:#c62828;font-weight:600}
.status-ok{color:#1a7f37}.status-failed,.status-interrupted{color:#c62828}
pre{background:#f6f8fa;padding:.6em;overflow-x:auto;font-size:.85em;white-space:pre-wrap}
figure{margin:1em 0}figure img{max-width:100%;border:1px solid #ddd}
figcaption{font-size:.9em;color:#555}.muted{color:#777}
.error{border-left:4px solid #c62828;padding-left:.8em}
"""


def metric_unit(name: str) -> str:
    """SI unit of a metric of :func:`cranefmu.analysis.metrics.compute_metrics`: errors and
    skew m, ``*_deg`` degrees, ``peak_force.*`` N, times s, the rest 1."""
    if name.endswith("_deg"):
        return "deg"
    if name.startswith("peak_force."):
        return "N"
    if "error" in name or "skew" in name:
        return "m"
    if name in ("wall_time_s", "t_motion_end", "settle_time", "step"):
        return "s"
    return "1"


def _e(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _num(v: float, unit: str) -> tuple[str, str]:
    """Display text and display unit of a value in SI unit ``unit``."""
    disp, f = _DISPLAY.get(unit, (unit, 1.0))
    if not math.isfinite(v):
        return str(v), disp
    return f"{v * f:.4g}", disp


class _Raw(str):
    """Already-escaped HTML for a table cell."""


class _Cell(str):
    """A finished ``<td>`` element."""


def _cell(v: Any, cls: str = "") -> str:
    text = v if isinstance(v, _Raw) else _e("" if v is None else v)
    return f"<td class=\"{cls}\">{text}</td>" if cls else f"<td>{text}</td>"


def _table(headers: Sequence[str], rows: Iterable[Sequence[Any]], table_id: str = "") -> str:
    head = "".join(f"<th>{_e(h)}</th>" for h in headers)
    body = []
    for row in rows:
        body.append("<tr>" + "".join(c if isinstance(c, _Cell) else _cell(c) for c in row)
                    + "</tr>")
    ident = f" id=\"{_e(table_id)}\"" if table_id else ""
    return (f"<table{ident}><thead><tr>{head}</tr></thead><tbody>\n" + "\n".join(body)
            + "\n</tbody></table>")


def _value_cell(v: float | None, unit: str) -> _Cell:
    if v is None:
        return _Cell('<td class="num">—</td>')
    text, _ = _num(float(v), unit)
    return _Cell(f'<td class="num" data-value="{_e(repr(float(v)))}">{_e(text)}</td>')


def _verdict_cell(ok: bool | None) -> _Cell:
    if ok is None:
        return _Cell("<td></td>")
    return _Cell('<td class="pass">pass</td>' if ok else '<td class="fail">FAIL</td>')


def _figure(path: Path, caption: str) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return (f'<figure><img alt="{_e(caption)}" data-file="{_e(path.name)}" '
            f'src="data:image/png;base64,{data}"><figcaption>{_e(caption)}</figcaption>'
            "</figure>")


def _page(title: str, parts: Iterable[str]) -> str:
    stamp = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{_e(title)}</title><style>{_CSS}</style></head><body>\n"
            f"<h1>{_e(title)}</h1>\n<p class=\"muted\">written by cranefmu, {stamp}</p>\n"
            + "\n".join(parts) + "\n</body></html>\n")


def _metrics_section(metrics: Mapping[str, Any], limits: Mapping[str, float],
                     heading: str) -> str:
    checks = {n: (lim, ok) for n, _v, lim, ok in check_limits(metrics, limits)}
    names = [n for n in METRIC_NAMES if n in metrics or n in limits]
    names += sorted(n for n in metrics if n.startswith("peak_force."))
    names += [n for n in limits if n not in names]
    rows = []
    for n in names:
        unit = metric_unit(n)
        v = metrics.get(n)
        value = float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None
        lim, ok = checks.get(n, (None, None))
        bound = "≥" if n in LOWER_BOUNDS else "≤"
        rows.append([_Cell(f"<td><code>{_e(n)}</code></td>"), _value_cell(value, unit),
                     _DISPLAY.get(unit, (unit, 1))[0],
                     _Cell(f'<td class="num" data-limit="{_e(repr(float(lim)))}">{bound} '
                           f'{_e(_num(float(lim), unit)[0])}</td>') if lim is not None
                     else "", _verdict_cell(ok)])
    n_fail = sum(1 for _lim, ok in checks.values() if not ok)
    verdict = ("" if not checks else
               f'<p class="{"fail" if n_fail else "pass"}">'
               f'{"limits met" if not n_fail else f"{n_fail} of {len(checks)} limits not met"}'
               "</p>")
    extra = [f"{k} = {metrics[k]}" for k in ("max_skew_source", "t_motion_end", "settle_time")
             if k in metrics]
    return (f"<h2>{_e(heading)}</h2>\n{verdict}\n"
            + _table(["metric", "value", "unit", "limit", "result"], rows, "metrics")
            + (f'\n<p class="muted">{_e("; ".join(extra))}</p>' if extra else ""))


def fmu_info(meta: Mapping[str, Any]) -> list[dict[str, str]]:
    """Per FMU of a run (``meta["fmus"]``): instance, model, GUID, FMI version, generation
    tool, description, path; read from the FMU's modelDescription.xml when the file is
    still there (``note`` says when its GUID differs from the one recorded at run time)."""
    from ..cosim.checks import read_model_description

    out = []
    for f in meta.get("fmus", []):
        row = {"instance": str(f.get("name", "")), "model": str(f.get("model_name", "")),
               "guid": str(f.get("guid", "")), "fmi_version": "", "generation_tool": "",
               "description": "", "path": str(f.get("path", "")), "note": ""}
        try:
            md = read_model_description(row["path"])
        except Exception as exc:  # the report is still written without the file
            row["note"] = f"modelDescription not readable: {exc}"
        else:
            row.update(fmi_version=str(md.fmiVersion or ""),
                       generation_tool=str(md.generationTool or ""),
                       description=str(md.description or ""),
                       model=str(md.modelName or row["model"]))
            if row["guid"] and md.guid != row["guid"]:
                row["note"] = f"the file's GUID is now {md.guid} (rebuilt since the run)"
            row["guid"] = row["guid"] or str(md.guid)
        out.append(row)
    return out


def _fmus_section(meta: Mapping[str, Any]) -> str:
    rows = [[r["instance"], r["model"], _Raw(f"<code>{_e(r['guid'])}</code>"), r["fmi_version"],
             r["generation_tool"], r["description"],
             _Raw(f"<code>{_e(r['path'])}</code>"
                  + (f"<br><span class=\"fail\">{_e(r['note'])}</span>" if r["note"] else ""))]
            for r in fmu_info(meta)]
    sets = []
    for f in meta.get("fmus", []):
        params = f.get("parameters") or {}
        if params:
            sets.append(f"<details><summary>{_e(f.get('name', ''))}: "
                        f"{len(params)} values set by the config</summary><pre>"
                        + _e("\n".join(f"{k} = {v!r}" for k, v in params.items()))
                        + "</pre></details>")
    return ("<h2>FMUs</h2>\n" + _table(["instance", "model", "GUID", "FMI version",
                                        "generation tool", "description", "file"], rows,
                                       "fmus") + "".join(sets))


def _stepping_section(meta: Mapping[str, Any]) -> str:
    def g(k: str, unit: str = "") -> str:
        v = meta.get(k)
        return "—" if v is None else f"{v:g} {unit}".strip() if isinstance(v, float) else str(v)

    rows = [["algorithm", g("algorithm")],
            ["stepping order", " → ".join(meta.get("order", []))],
            ["communication step", g("step", "s")],
            ["start … stop", f"{g('start', 's')} … {g('stop', 's')}"],
            ["recorded every", f"{meta.get('decimation', 1)} step(s)"],
            ["doStep time limit", g("step_timeout", "s")],
            ["unconnected inputs", ", ".join(meta.get("unconnected_inputs", [])) or "none"]]
    conns = meta.get("connections", [])
    listing = ("<details><summary>" + _e(f"{len(conns)} connections") + "</summary><pre>"
               + _e("\n".join(conns)) + "</pre></details>") if conns else ""
    return ("<h2>Stepping</h2>\n" + _table(["setting", "value"], rows, "stepping") + listing)


def _error_section(error: Mapping[str, Any], meta: Mapping[str, Any]) -> str:
    models = {f.get("name"): f.get("model_name") for f in meta.get("fmus", [])}
    inst = str(error.get("instance", "")) or "(master)"
    model = models.get(error.get("instance"))
    t = error.get("time")
    kind = "Interrupted" if error.get("interrupted") else "Simulation failed"
    head = (f"{kind}: FMU {inst}{f' ({model})' if model else ''}, call "
            f"{error.get('call', '?')}, t = {t:.6g} s" if isinstance(t, (int, float))
            else f"{kind}: FMU {inst}, call {error.get('call', '?')}")
    log = error.get("log") or []
    return ('<h2>Error</h2>\n<div class="error" id="error">'
            f'<p class="fail">{_e(head)}</p><pre>{_e(error.get("message", ""))}</pre>'
            + (f"<p>FMU log ({len(log)} messages):</p><pre>{_e(chr(10).join(log))}</pre>"
               if log else "")
            + "<details><summary>error.json</summary><pre>"
            + _e(json.dumps(dict(error), indent=2)) + "</pre></details></div>")


def _figures(paths: Iterable[Path]) -> str:
    parts = [_figure(p, FIGURE_CAPTIONS.get(p.name, p.stem.replace("_", " ")))
             for p in paths]
    return "<h2>Figures</h2>\n" + ("\n".join(parts) if parts else
                                  '<p class="muted">no figures</p>')


def write_run_report(out_dir: Path | str, *, description: str = "",
                     limits: Mapping[str, float] | None = None,
                     settle_time: float | None = None, config: Path | str | None = None,
                     title: str | None = None) -> Path:
    """Write ``report.html`` of the run whose files are in ``out_dir``.

    Reads ``results.npz`` (settings and FMUs from its metadata), ``metrics.json`` (computed
    from the results when absent, e.g. after a failure), ``error.json``, ``plots/*.png``
    and the animation, whichever exist.

    Args:
        out_dir: Results folder of ``cranefmu run``.
        description: Scenario description (the config's text).
        limits: Metric limits of the config (``[metrics.limits]``).
        settle_time: s; settle time for metrics computed here (None: the default).
        config: The config file, shown in the report.
        title: Page title (default: from the config's name).

    Returns:
        The path of the report.
    """
    out = Path(out_dir)
    limits = dict(limits or {})
    npz = out / "results.npz"
    results = Results.load(npz) if npz.is_file() else None
    meta = results.meta if results is not None else {}
    # Files older than results.npz belong to an earlier run into the same folder (e.g.
    # plots kept by --no-plots): not shown.
    t_run = npz.stat().st_mtime if npz.is_file() else 0.0

    def current(p: Path) -> bool:
        return p.is_file() and p.stat().st_mtime >= t_run

    error = None
    if (out / "error.json").is_file():
        error = json.loads((out / "error.json").read_text())
    status = "failed" if error and not error.get("interrupted") else \
        "interrupted" if error else str(meta.get("status", "ok" if results else "no results"))
    name = Path(config).name if config else out.name
    parts = [f'<p>status: <strong class="status-{_e(status)}">{_e(status)}</strong>'
             + (f" — {len(results)} recorded points, t = {results.time[0]:g} … "
                f"{results.time[-1]:g} s" if results is not None and len(results) else "")
             + (f", wall time {meta['wall_time_s']:.3g} s" if "wall_time_s" in meta else "")
             + "</p>"]
    if error is not None:
        parts.append(_error_section(error, meta))
    parts.append("<h2>Scenario</h2>\n"
                 + (f"<p>config: <code>{_e(config)}</code></p>" if config else "")
                 + (f"<pre>{_e(description.strip())}</pre>" if description.strip()
                    else '<p class="muted">no description</p>'))
    if meta:
        parts += [_fmus_section(meta), _stepping_section(meta)]
    metrics: dict[str, Any] = {}
    if current(out / "metrics.json"):
        metrics = json.loads((out / "metrics.json").read_text())
        heading = "Metrics"
    elif results is not None and len(results) > 1:
        metrics = compute_metrics(results, {"settle_time": settle_time}
                                  if settle_time is not None else None)
        heading = f"Metrics of the partial run (up to t = {results.time[-1]:.6g} s)"
    else:
        heading = "Metrics (none: nothing was recorded)"
    parts.append(_metrics_section(metrics, limits, heading))
    anim = next((out / a for a in ANIMATION_FILES if current(out / a)), None)
    if anim is not None:
        parts.append(f'<h2>Animation</h2>\n<p><a id="animation" href="{_e(anim.name)}">'
                     f"{_e(anim.name)}</a> ({anim.stat().st_size / 1e6:.2g} MB, next to this "
                     "file)</p>")
    pngs = sorted(filter(current, (out / "plots").glob("*.png")),
                  key=lambda p: (list(FIGURE_CAPTIONS).index(p.name)
                                 if p.name in FIGURE_CAPTIONS else len(FIGURE_CAPTIONS), p.name))
    parts.append(_figures(pngs))
    path = out / REPORT_HTML
    path.write_text(_page(title or f"cranefmu run: {name}", parts), encoding="utf-8")
    (out / REPORT_INPUTS).write_text(json.dumps(
        {"description": description, "limits": limits, "settle_time": settle_time,
         "config": str(config) if config else None, "title": title}, indent=1) + "\n")
    return path


def refresh_run_report(out_dir: Path | str) -> Path | None:
    """Write the run report of ``out_dir`` again from the inputs it was written with (e.g.
    to link an animation made later); None when the folder has no report."""
    inputs = Path(out_dir) / REPORT_INPUTS
    if not inputs.is_file() or not (Path(out_dir) / REPORT_HTML).is_file():
        return None
    return write_run_report(out_dir, **json.loads(inputs.read_text()))


def write_sweep_report(out_dir: Path | str, records: Sequence[Mapping[str, Any]], *,
                       variables: Sequence[str], metric: str, plots: Iterable[Path] = (),
                       limits: Mapping[str, float] | None = None, sweep: Path | str = "",
                       base: Path | str = "", summary: str = "",
                       table: str = "results.csv") -> Path:
    """Write ``report.html`` of a sweep into ``out_dir``.

    Args:
        out_dir: The sweep's output folder.
        records: One record per variant (``id, kind, values, status, error, metrics``).
        variables: The varied variables (table columns).
        metric: The sweep's main metric (heat map and histogram).
        plots: PNG files to embed (heat map, histogram).
        limits: The base scenario's limits; each variant is checked against them.
        sweep: The sweep file, shown.
        base: The base scenario config, shown.
        summary: Text with counts and percentiles (shown as is).
        table: Name of the CSV table next to the report (linked).

    Returns:
        The path of the report.
    """
    out = Path(out_dir)
    limits = dict(limits or {})
    records = list(records)
    present = {m for r in records for m in r.get("metrics", {})}
    cols = [m for m in METRIC_NAMES if m in present and m not in ("wall_time_s",
                                                                   "real_time_factor")]
    if metric in present and metric not in cols:
        cols.insert(0, metric)
    n_ok = sum(1 for r in records if r.get("status") == "ok")
    parts = [f"<p>sweep file: <code>{_e(sweep)}</code><br>base scenario: <code>{_e(base)}"
             f"</code><br>{len(records)} variants: <span class=\"pass\">{n_ok} ok</span>, "
             f"<span class=\"{'fail' if n_ok < len(records) else 'muted'}\">"
             f"{len(records) - n_ok} failed</span>; full table: <a href=\"{_e(table)}\">"
             f"{_e(table)}</a></p>"]
    if summary:
        parts.append(f"<pre>{_e(summary)}</pre>")
    if limits:
        parts.append("<p>limits of the base scenario: " + _e(", ".join(
            f"{k} {'≥' if k in LOWER_BOUNDS else '≤'} {v:g} {metric_unit(k)}"
            for k, v in limits.items())) + "</p>")
    failed = [r for r in records if r.get("status") != "ok"]
    if failed:
        parts.append("<h2>Failed variants</h2>\n" + _table(
            ["variant", *variables, "status", "error"],
            [[r["id"], *(_fmt_value(r.get("values", {}).get(v)) for v in variables),
              r.get("status", ""), _Raw(f"<pre>{_e(r.get('error', ''))}</pre>")]
             for r in failed], "failed"))
    parts.append(_figures(plots).replace("<h2>Figures</h2>", "<h2>Heat map and histogram</h2>"))
    rows = []
    for r in records:
        mets = r.get("metrics", {})
        checks = check_limits(mets, limits) if limits and r.get("status") == "ok" else []
        bad = [n for n, _v, _l, ok in checks if not ok]
        verdict: Any = ""
        if checks:
            verdict = _Cell('<td class="pass">pass</td>' if not bad else
                            f'<td class="fail">FAIL: {_e(", ".join(bad))}</td>')
        err = str(r.get("error", "")).splitlines()
        rows.append([r["id"], r.get("kind", ""),
                     *(_fmt_value(r.get("values", {}).get(v)) for v in variables),
                     *(_value_cell(mets.get(m), metric_unit(m)) for m in cols),
                     _Cell(f'<td class="status-{_e(r.get("status", ""))}">'
                           f'{_e(r.get("status", ""))}</td>'), verdict,
                     err[0] if err else ""])
    heads = ["variant", "kind", *variables,
             *(f"{m} [{_DISPLAY.get(metric_unit(m), ('', 1))[0]}]" for m in cols),
             "status", "limits", "error"]
    parts.append("<h2>Variants</h2>\n" + _table(heads, rows, "variants"))
    path = out / REPORT_HTML
    title = f"cranefmu sweep: {Path(sweep).name if sweep else out.name}"
    path.write_text(_page(title, parts), encoding="utf-8")
    return path


def _fmt_value(v: Any) -> str:
    return "" if v is None else f"{v:.6g}" if isinstance(v, float) else str(v)
