"""Property-based: mutated versions of every shipped config never crash the CLI.

Hypothesis takes each ``sim_configs/*.toml``, applies one to three mutations (drop a key,
rename a key, replace a value by one of the wrong type, by an out-of-range / huge /
negative / non-finite number, point an FMU path somewhere bad, break the trajectory's
JSON path) and feeds the result to ``cranefmu check`` in a subprocess with a timeout. Each
example must either succeed (exit 0, "ok") or be refused with exit 2 and a message on
stderr that names the file, never with a traceback and never by hanging. A handful of
examples also go through ``cranefmu run`` with a 50 ms stop time and the reference 1 ms
step forced by ``--set``: exit 0, 1 (the simulation stopped with a report, e.g. the crane
hit a workspace limit) or 2, again with a message and without a traceback.

The examples are derandomised (fixed seed) so CI sees the same cases every time; the
counts are small because every example is a Python start-up (~0.5 s).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, event, given, seed, settings
from hypothesis import strategies as st

from cranefmu.cosim.config import tomllib

REPO = Path(__file__).resolve().parents[1]
CONFIGS = sorted((REPO / "sim_configs").glob("*.toml"))
CLI = [sys.executable, "-m", "cranefmu"]


# -- a minimal TOML writer: everything as inline tables --------------------------------------

def _key(k: str) -> str:
    return k if k and all(c.isalnum() or c in "_-" for c in k) else json.dumps(k)


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # JSON escapes are valid TOML basic-string escapes
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


def dumps(tree: dict[str, Any]) -> str:
    """TOML text of ``tree`` (top-level keys; nested tables inline)."""
    return "".join(f"{_key(k)} = {_value(v)}\n" for k, v in tree.items())


def test_toml_writer_round_trips_every_shipped_config() -> None:
    for path in CONFIGS:
        tree = tomllib.loads(path.read_text())
        assert tomllib.loads(dumps(tree)) == tree, path.name


# -- mutations ---------------------------------------------------------------------------

def _paths(node: Any, prefix: tuple = ()) -> list[tuple]:
    """Every path (tuple of keys / list indices) to a node below ``node``."""
    out = []
    if isinstance(node, dict):
        for k, v in node.items():
            out.append((*prefix, k))
            out += _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out.append((*prefix, i))
            out += _paths(v, (*prefix, i))
    return out


def _parent(tree: Any, path: tuple) -> Any:
    node = tree
    for p in path[:-1]:
        node = node[p]
    return node


WRONG_TYPES = st.sampled_from(["text", "", 1, 0, -1, True, False, 1.5, [], [1, "a"], {},
                               {"x": 1}])
BAD_NUMBERS = st.sampled_from([0.0, -1.0, -1e300, 1e300, 1e12, -1e-12, 1e-300, math.nan,
                               math.inf, -math.inf, 0, -5, 10**15, 2**63 - 1])
BAD_FMU_PATHS = st.sampled_from(["", "nonexistent.fmu", "../fmus/Nope.fmu", "/", ".",
                                 "../sim_configs", "reference_xyz.toml", "/dev/null",
                                 "../fmus/CranePlant.fmu/extra", "x" * 300])
BAD_JSON = st.sampled_from(["", "[", "{}", "[]", "[1, 2]", '[{"x": 1}]', "null",
                            '[{"t": 0, "x": 1e300, "y": 0, "z": -2}]',
                            '[{"t": 0, "x": 4, "y": 99, "z": -2}, {"x": 5, "y": 0, "z": -2}]',
                            '[{"t": 0, "x": 4, "y": 0, "z": 3}]',
                            '[{"t": 5, "x": 4, "y": 0, "z": -2}, {"t": 1, "x": 5, "y": 0, '
                            '"z": -2}]'])


@st.composite
def mutated(draw: st.DrawFn) -> tuple[str, dict[str, Any], list[str]]:
    """(config name, mutated tree, what was done)."""
    path = draw(st.sampled_from(CONFIGS))
    tree = tomllib.loads(path.read_text())
    done: list[str] = []
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(tree)
        kind = draw(st.sampled_from(["drop", "rename", "type", "number", "fmu_path",
                                     "json_path"]))
        if not paths:
            break
        if kind == "fmu_path":
            targets = [p for p in paths if p[-1] == "path" and len(p) == 3 and p[0] == "fmus"]
        elif kind == "json_path":
            targets = [p for p in paths if p[-1] == "path" and "parameters" in p]
        elif kind == "number":
            targets = [p for p in paths if isinstance(_parent(tree, p)[p[-1]], int | float)
                       and not isinstance(_parent(tree, p)[p[-1]], bool)]
        elif kind == "rename":
            targets = [p for p in paths if isinstance(p[-1], str)]
        else:
            targets = paths
        if not targets:
            continue
        target = draw(st.sampled_from(targets))
        parent = _parent(tree, target)
        key = target[-1]
        if kind == "drop":
            del parent[key]
        elif kind == "rename":
            parent[key + draw(st.sampled_from(["_x", "X", "2", " "]))] = parent.pop(key)
        elif kind == "type":
            parent[key] = draw(WRONG_TYPES)
        elif kind == "number":
            old = parent[key]
            new = draw(st.one_of(BAD_NUMBERS, st.just(-old), st.just(old * 1e6)))
            parent[key] = new
        elif kind == "fmu_path":
            parent[key] = draw(BAD_FMU_PATHS)
        else:
            parent[key] = draw(BAD_JSON)
        done.append(f"{kind} {'.'.join(map(str, target))}")
    return path.name, tree, done


def _cli(args: list[str], timeout: float) -> subprocess.CompletedProcess:
    try:
        return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=timeout,
                              cwd=REPO)
    except subprocess.TimeoutExpired:
        pytest.fail(f"cranefmu {' '.join(args)} did not finish within {timeout:g} s (hang)")


def _judge(proc: subprocess.CompletedProcess, allowed: tuple[int, ...], what: str) -> None:
    out = proc.stdout + proc.stderr
    assert "Traceback" not in out, f"{what}: traceback\n{out[-3000:]}"
    assert proc.returncode in allowed, f"{what}: exit {proc.returncode}\n{out[-3000:]}"
    if proc.returncode == 0:
        return
    assert proc.stderr.strip(), f"{what}: exit {proc.returncode} without a message"
    if proc.returncode == 2:
        assert "error" in proc.stderr, f"{what}: {proc.stderr}"


def _write(tree: dict[str, Any], folder: Path, name: str) -> Path:
    # Same folder depth as sim_configs/, so relative paths keep their meaning.
    cfg = folder / "sim_configs" / name
    cfg.parent.mkdir(parents=True, exist_ok=True)
    cfg.write_text(dumps(tree))
    return cfg


@pytest.mark.slow
@seed(20261214)
@settings(max_examples=40, deadline=None, derandomize=False, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(case=mutated())
def test_mutated_configs_are_checked_or_refused_cleanly(fmu_dir, case) -> None:
    name, tree, done = case
    with tempfile.TemporaryDirectory() as tmp:
        cfg = _write(tree, Path(tmp), name)
        proc = _cli(["check", str(cfg), "--fmu-dir", str(fmu_dir)], timeout=60)
        _judge(proc, (0, 2), f"check {name} after {done}")
        event(f"check exit {proc.returncode}")
        if proc.returncode == 0:
            assert ": ok" in proc.stdout


@pytest.mark.slow
@seed(7)
@settings(max_examples=6, deadline=None, derandomize=False, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(case=mutated())
def test_mutated_configs_run_briefly_or_stop_cleanly(fmu_dir, case) -> None:
    name, tree, done = case
    with tempfile.TemporaryDirectory() as tmp:
        cfg = _write(tree, Path(tmp), name)
        proc = _cli(["run", str(cfg), "--fmu-dir", str(fmu_dir), "--stop", "0.05",
                     "--set", "simulation.step=0.001", "--set", "simulation.start=0.0",
                     "--out", str(Path(tmp) / "out"), "--no-plots"], timeout=90)
        _judge(proc, (0, 1, 2), f"run {name} after {done}")
        event(f"run exit {proc.returncode}")
