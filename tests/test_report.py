"""HTML reports (cranefmu.analysis.report): parsed with the standard library's HTML parser;
every metric and limit with the right verdict, every figure embedded byte for byte, the FMUs
as their modelDescription says, nothing from the network, escaped text; a failed run's
report names the FMU, the call and the time; the sweep report."""

from __future__ import annotations

import base64
import json
import os
import shutil
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import pytest
from fmpy import read_model_description
from PIL import Image

from cranefmu import sweep as sw
from cranefmu.analysis.report import refresh_run_report, write_run_report, write_sweep_report
from cranefmu.cli import main
from cranefmu.cosim.config import load_scenario
from cranefmu.cosim.results import Results

REPO = Path(__file__).resolve().parents[1]
REFERENCE = REPO / "sim_configs" / "reference_xyz.toml"
VOID = {"meta", "img", "br", "hr", "input", "link", "col", "source", "wbr"}


class Page(HTMLParser):
    """Parsed report: balanced tags, tables by id (rows of (attrs, text) cells), images,
    links, every tag name and the text."""

    def __init__(self, text: str) -> None:
        super().__init__(convert_charrefs=True)
        self.stack: list[str] = []
        self.tags: list[str] = []
        self.tables: dict[str, list[list[tuple[dict, str]]]] = {}
        self.imgs: list[dict] = []
        self.links: list[dict] = []
        self.ids: set[str] = set()
        self.text: list[str] = []
        self._table: str | None = None
        self._cell: tuple[dict, list[str]] | None = None
        self._id_text: list[tuple[str, list[str]]] = []
        self.feed(text)
        self.close()
        assert not self.stack, f"unclosed tags: {self.stack}"

    def handle_starttag(self, tag: str, attrs: list) -> None:
        a = {k: (v or "") for k, v in attrs}
        self.tags.append(tag)
        if tag not in VOID:
            self.stack.append(tag)
        if tag == "table":
            self._table = a.get("id", f"table{len(self.tables)}")
            self.tables[self._table] = []
        elif tag == "tr" and self._table is not None:
            self.tables[self._table].append([])
        elif tag in ("td", "th") and self._table is not None:
            self._cell = (a, [])
        elif tag == "img":
            self.imgs.append(a)
        elif tag in ("a", "link", "script", "iframe", "source"):
            self.links.append({"tag": tag, **a})
        if "id" in a:
            self.ids.add(a["id"])
            self._id_text.append((a["id"], []))

    def handle_endtag(self, tag: str) -> None:
        assert self.stack and self.stack[-1] == tag, f"</{tag}> closes {self.stack[-1:]}"
        self.stack.pop()
        if tag in ("td", "th") and self._cell is not None and self._table is not None:
            self.tables[self._table][-1].append((self._cell[0], "".join(self._cell[1])))
            self._cell = None
        elif tag == "table":
            self._table = None

    def handle_data(self, data: str) -> None:
        self.text.append(data)
        if self._cell is not None:
            self._cell[1].append(data)
        for _, buf in self._id_text:
            buf.append(data)

    def section(self, ident: str) -> str:
        return "".join(next(buf for i, buf in self._id_text if i == ident))

    def rows(self, table: str) -> dict[str, list[tuple[dict, str]]]:
        """Body rows of a table by the text of their first cell."""
        return {r[0][1].strip(): r for r in self.tables[table][1:]}


def _check_self_contained(page: Page) -> None:
    assert "script" not in page.tags and "iframe" not in page.tags and "link" not in page.tags
    for a in page.imgs:
        assert a["src"].startswith("data:image/png;base64,"), a["src"][:60]
    for a in page.links:
        href = a.get("href", "")
        assert "://" not in href and not href.startswith("//"), href


@pytest.fixture(scope="module")
def reference_report(short_reference_run: Path) -> Path:
    """The report ``cranefmu run`` wrote for the short reference run."""
    return short_reference_run / "report.html"


def test_run_report_has_every_metric_limit_figure_and_fmu(reference_report: Path,
                                                          fmu_dir: Path) -> None:
    out = reference_report.parent
    page = Page(reference_report.read_text(encoding="utf-8"))
    _check_self_contained(page)
    metrics = json.loads((out / "metrics.json").read_text())
    limits = load_scenario(REFERENCE, fmu_dir=fmu_dir).metrics.limits
    rows = page.rows("metrics")
    numeric = {k: v for k, v in metrics.items() if isinstance(v, float)
               and k not in ("t_motion_end", "settle_time", "step")}
    assert numeric and set(numeric) <= set(rows)
    for name, value in numeric.items():
        assert float(rows[name][1][0]["data-value"]) == value, name
    assert set(limits) <= set(rows)
    for name, lim in limits.items():
        cells = rows[name]
        assert float(cells[3][0]["data-limit"]) == lim
        # Independent verdict: every limit of this config is an upper bound.
        expected = name in metrics and metrics[name] <= lim
        assert cells[4][1] == ("pass" if expected else "FAIL"), name
    # The 6 s run ends before the reference stops: no steady window, those limits fail.
    assert rows["steady_state_error"][4][1] == "FAIL"
    assert rows["max_error_3d"][4][1] == "pass"

    embedded = {a["data-file"]: base64.b64decode(a["src"].split(",", 1)[1])
                for a in page.imgs}
    pngs = {p.name: p.read_bytes() for p in (out / "plots").glob("*.png")}
    assert len(pngs) == 6 and embedded == pngs

    fmus = page.rows("fmus")
    meta = Results.load(out / "results.npz").meta
    assert list(fmus) == ["trajectory", "plant", "controller"]
    for f in meta["fmus"]:
        md = read_model_description(f["path"])
        cells = [c[1] for c in fmus[f["name"]]]
        assert cells[1:5] == [md.modelName, md.guid, "2.0", md.generationTool]
    stepping = {r[0][1]: r[1][1] for r in page.tables["stepping"][1:]}
    assert stepping["stepping order"] == "trajectory → plant → controller"
    assert stepping["communication step"] == "0.001 s"
    assert stepping["algorithm"] == "gauss-seidel"
    text = "".join(page.text)
    assert "Shared reference scenario" in text and "error" not in page.ids
    assert "m_load = 2100.0" in text and "friction_scale = 1.3" in text  # values set


def test_run_report_escapes_text_and_links_the_animation(short_reference_run: Path,
                                                         tmp_path: Path) -> None:
    out = tmp_path / "run"
    shutil.copytree(short_reference_run, out)
    p = write_run_report(out, description="<script>alert('x')</script> & more",
                         limits={"no_such_metric": 1.0, "max_error_3d": 1e-9})
    assert "animation" not in Page(p.read_text(encoding="utf-8")).ids
    # An animation made later: the report is written again from its saved inputs.
    (out / "animation.gif").write_bytes(b"GIF89a")
    assert refresh_run_report(out) == p
    page = Page(p.read_text(encoding="utf-8"))
    _check_self_contained(page)
    assert "<script>alert('x')</script> & more" in "".join(page.text)
    assert [a["href"] for a in page.links if a["tag"] == "a"] == ["animation.gif"]
    rows = page.rows("metrics")
    assert rows["no_such_metric"][1][1] == "—" and rows["no_such_metric"][4][1] == "FAIL"
    assert rows["max_error_3d"][4][1] == "FAIL"  # 0.2 mm > 1e-9 m


@pytest.fixture(scope="module")
def failed_run(fmu_dir: Path, tmp_path_factory) -> Path:
    """The reference scenario on a runway ending at 4.05 m: the bridge (starting at 4 m)
    runs into the end and the plant's doStep fails."""
    out = tmp_path_factory.mktemp("failed") / "run"
    # In a child process: pythonfmu's C++ layer may crash the process after repeated Python
    # exceptions in FMUs (see tests/robust_script.py), and this run ends in one.
    p = subprocess.run([sys.executable, "-m", "cranefmu", "run", str(REFERENCE), "--fmu-dir",
                        str(fmu_dir), "--out", str(out), "--stop", "6",
                        "--set", "plant.x_max=4.05"], capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 1, p.stderr
    assert f"report: {out / 'report.html'}" in p.stderr
    return out


@pytest.mark.slow
def test_failed_run_report_names_the_fmu_the_call_and_the_time(failed_run: Path) -> None:
    page = Page((failed_run / "report.html").read_text(encoding="utf-8"))
    _check_self_contained(page)
    err = json.loads((failed_run / "error.json").read_text())
    r = Results.load(failed_run / "results.npz")
    # Independent: the failure is where the recorded bridge reaches the runway end.
    assert r["plant.x_bridge_right"][-1] == pytest.approx(4.05, abs=2e-3)
    assert err["time"] == pytest.approx(r.time[-1])
    box = page.section("error")
    assert f"FMU plant (CranePlant), call fmi2DoStep, t = {err['time']:.6g} s" in box
    assert "bridge left the runway" in box and "x_bridge_right" in box
    assert "status: failed" in "".join(page.text)
    rows = page.rows("metrics")
    assert float(rows["max_error_3d"][1][0]["data-value"]) > 0
    assert "partial run" in "".join(page.text)
    assert len(page.imgs) == len(list((failed_run / "plots").glob("*.png"))) == 6


def test_refresh_without_a_report_does_nothing(tmp_path: Path) -> None:
    assert refresh_run_report(tmp_path) is None and not list(tmp_path.iterdir())


def test_sweep_report_lists_variants_failures_and_plots(short_reference_run: Path,
                                                        tmp_path: Path) -> None:
    plots = sorted((short_reference_run / "plots").glob("*.png"))[:2]
    recs = [{"id": "g0000", "kind": "grid", "values": {"plant.m_load": 100.0},
             "status": "ok", "error": "", "metrics": {"max_error_3d": 3e-4, "max_skew": 1e-5}},
            {"id": "g0001", "kind": "grid", "values": {"plant.m_load": 5100.0},
             "status": "ok", "error": "", "metrics": {"max_error_3d": 0.03, "max_skew": 1e-5}},
            {"id": "r0000", "kind": "random", "values": {"plant.m_load": 2100.0},
             "status": "failed", "error": "CoSimulationError: plant <x> failed\nsecond line",
             "metrics": {}}]
    p = write_sweep_report(tmp_path, recs, variables=["plant.m_load"], metric="max_error_3d",
                           plots=plots, limits={"max_error_3d": 0.02}, sweep="s.toml",
                           base="base.toml", summary="3 variants")
    page = Page(p.read_text(encoding="utf-8"))
    _check_self_contained(page)
    rows = page.rows("variants")
    assert list(rows) == ["g0000", "g0001", "r0000"]
    assert float(rows["g0000"][3][0]["data-value"]) == 3e-4
    assert [c[1] for c in rows["g0000"]][-2:] == ["pass", ""]
    assert rows["g0001"][-2][1] == "FAIL: max_error_3d"
    assert rows["r0000"][-3][1] == "failed" and rows["r0000"][-1][1] == \
        "CoSimulationError: plant <x> failed"
    failed = page.rows("failed")
    assert list(failed) == ["r0000"] and "second line" in failed["r0000"][-1][1]
    assert {a["data-file"] for a in page.imgs} == {q.name for q in plots}
    assert [a["href"] for a in page.links if a["tag"] == "a"] == ["results.csv"]


def _without_ffmpeg(monkeypatch: pytest.MonkeyPatch) -> None:
    """PATH without any folder holding an ffmpeg: the default animation format is GIF."""
    keep = [d for d in os.environ.get("PATH", "").split(os.pathsep)
            if d and not (Path(d) / "ffmpeg").exists()]
    monkeypatch.setenv("PATH", os.pathsep.join(keep))


def test_cranefmu_animate_writes_the_gif_and_links_it_from_the_report(
        short_reference_run: Path, tmp_path: Path, capsys, monkeypatch) -> None:
    _without_ffmpeg(monkeypatch)
    d = tmp_path / "run"
    shutil.copytree(short_reference_run, d)
    assert "animation" not in Page((d / "report.html").read_text(encoding="utf-8")).ids
    assert main(["animate", str(d), "--fps", "5", "--speed", "2"]) == 0
    with Image.open(d / "animation.gif") as im:
        assert im.n_frames == 16  # floor(6 s * 5 / 2) + 1
    page = Page((d / "report.html").read_text(encoding="utf-8"))
    assert [a["href"] for a in page.links if a["tag"] == "a"] == ["animation.gif"]
    assert "Shared reference scenario" in "".join(page.text)  # written from its inputs
    assert "animation.gif" in capsys.readouterr().out


def test_cranefmu_animate_usage_errors_exit_2(short_reference_run: Path, tmp_path: Path,
                                              monkeypatch, capsys) -> None:
    assert main(["animate", str(tmp_path)]) == 2
    assert "results.npz" in capsys.readouterr().err
    monkeypatch.setenv("PATH", str(tmp_path))
    assert main(["animate", str(short_reference_run), "--out", str(tmp_path / "a.mp4")]) == 2
    assert "ffmpeg" in capsys.readouterr().err
    assert main(["animate", str(short_reference_run), "--out", str(tmp_path / "a.gif"),
                 "--fps", "0"]) == 2
    assert "--fps" in capsys.readouterr().err


def test_sweep_writes_its_report(tmp_path: Path, fmu_paths: dict[str, Path]) -> None:
    from test_sweep import small_sweep

    spec = small_sweep(tmp_path, fmu_paths["Drive"])
    outcome = sw.run_sweep(spec, tmp_path / "out", workers=1, progress=False)
    assert outcome.report == tmp_path / "out" / "report.html"
    page = Page(outcome.report.read_text(encoding="utf-8"))
    _check_self_contained(page)
    rows = page.rows("variants")
    assert sorted(rows) == sorted(outcome.records)
    for vid, rec in outcome.records.items():
        status = [c[1] for c in rows[vid] if "status-" in c[0].get("class", "")]
        assert status == [rec["status"]]
    failed = {vid for vid, r in outcome.records.items() if r["status"] != "ok"}
    assert failed and set(page.rows("failed")) == failed
    for vid in failed:
        assert "dF_max" in page.rows("failed")[vid][-1][1]
    embedded = {a["data-file"]: base64.b64decode(a["src"].split(",", 1)[1])
                for a in page.imgs}
    assert embedded == {p.name: p.read_bytes() for p in outcome.plots}
    assert f"report: {outcome.report}" in sw.summary(spec, outcome)


@pytest.mark.slow
def test_run_with_animate_links_it_and_a_later_run_drops_stale_files(
        fmu_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _without_ffmpeg(monkeypatch)
    out = tmp_path / "run"
    args = ["run", str(REFERENCE), "--fmu-dir", str(fmu_dir), "--out", str(out), "--stop", "1"]
    assert main([*args, "--animate"]) == 0
    with Image.open(out / "animation.gif") as im:
        assert im.n_frames == 21  # 1 s at 20 frames per second
    page = Page((out / "report.html").read_text(encoding="utf-8"))
    assert [a["href"] for a in page.links if a["tag"] == "a"] == ["animation.gif"]
    assert len(page.imgs) == 6
    # Run again into the same folder without plots and animation: the old ones stay on
    # disk but are not reported as this run's.
    assert main([*args, "--no-plots"]) == 0
    page = Page((out / "report.html").read_text(encoding="utf-8"))
    assert not page.imgs and "animation" not in page.ids
