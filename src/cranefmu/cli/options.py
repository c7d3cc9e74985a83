"""Options shared by several sub-commands, each defined once, and reading a scenario from them."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ..cosim.config import ConfigError, load_scenario, tomllib
from ..cosim.scenario import Scenario


def add_fmu_dir(p: argparse.ArgumentParser) -> None:
    """``--fmu-dir DIR``: the folder replacing ``.../fmus/`` in the config's FMU paths."""
    p.add_argument("--fmu-dir", default=None,
                   help="take FMUs that the config expects in a folder named fmus/ "
                        "from this folder instead")


def add_stop(p: argparse.ArgumentParser) -> None:
    """``--stop T``: stop time in s, overriding the config's."""
    p.add_argument("--stop", type=float, default=None,
                   help="stop time, s (default: the config's)")


def add_set(p: argparse.ArgumentParser) -> None:
    """``--set KEY=VALUE`` (repeatable): config overrides, see :func:`parse_sets`."""
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a config value: inst.param=value, stop=2.0, "
                        "simulation.algorithm='jacobi' (TOML values); repeatable")


def add_scenario_options(p: argparse.ArgumentParser) -> None:
    """The positional scenario config plus ``--fmu-dir``, ``--set`` and ``--stop``."""
    p.add_argument("config", help="scenario config (.toml) or SSP archive (.ssp)")
    add_fmu_dir(p)
    add_set(p)
    add_stop(p)


def parse_sets(items: list[str] | None) -> dict[str, Any]:
    """``--set key=value`` entries; values are read as TOML values, else as strings.

    Raises:
        ValueError: An entry without ``=`` or without a key.
    """
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"--set {item!r}: expected key=value (e.g. plant.m_load=500)")
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw
        out[key.strip()] = value
    return out


def load_scenario_args(args: argparse.Namespace) -> Scenario:
    """The scenario named by the options of :func:`add_scenario_options`.

    Raises:
        ConfigError: A bad ``--set`` entry, or anything :func:`load_scenario` refuses.
    """
    try:
        overrides = parse_sets(args.set)
    except ValueError as exc:
        raise ConfigError(args.config, "--set", str(exc)) from None
    if args.stop is not None:
        overrides["stop"] = args.stop
    return load_scenario(Path(args.config), overrides or None, fmu_dir=args.fmu_dir)


def add_results_dir(p: argparse.ArgumentParser) -> None:
    """The positional results folder of a finished run."""
    p.add_argument("dir", help="folder written by `cranefmu run`")


def results_file(command: str, folder: str | Path) -> Path | None:
    """``folder/results.npz``, or None after saying on stderr that it does not exist."""
    npz = Path(folder) / "results.npz"
    if not npz.is_file():
        print(f"cranefmu {command}: {npz} does not exist (run `cranefmu run` first)",
              file=sys.stderr)
        return None
    return npz
