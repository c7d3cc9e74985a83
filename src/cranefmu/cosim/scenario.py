"""A scenario: the system the master runs plus the settings of its evaluation.

Read from a TOML config by :mod:`cranefmu.cosim.config` or from an SSP archive by
:mod:`cranefmu.cosim.ssp`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from .system import System

#: Scalar metrics that may carry acceptance limits (``[metrics.limits]``; computed by
#: :func:`cranefmu.analysis.metrics.compute_metrics`).
METRIC_NAMES: tuple[str, ...] = (
    "max_error_3d", "rms_error_3d", "max_error_x", "max_error_y", "max_error_z",
    "steady_state_error", "residual_sway_deg", "max_skew", "wall_time_s", "real_time_factor",
)
#: Metrics whose limit is a lower bound (all others are upper bounds).
LOWER_BOUNDS: frozenset[str] = frozenset({"real_time_factor"})
#: Default settle time, s after the end of the reference motion.
DEFAULT_SETTLE_TIME = 3.0

@dataclass
class MetricSettings:
    """Settings of :func:`cranefmu.analysis.metrics.compute_metrics`.

    Attributes:
        settle_time: s after the end of the reference motion before the steady window.
        limits: Acceptance bounds by metric name (same unit as the metric).
    """

    settle_time: float = DEFAULT_SETTLE_TIME
    limits: dict[str, float] = field(default_factory=dict)


@dataclass
class Scenario:
    """A checked scenario.

    Attributes:
        path: The config file (None when built in code or from SSP).
        system: What the master runs.
        metrics: Metric settings.
        description: Free text from the config.
        models: Instance name -> model name (from modelDescription.xml).
    """

    path: Path | None
    system: System
    metrics: MetricSettings = field(default_factory=MetricSettings)
    description: str = ""
    models: dict[str, str] = field(default_factory=dict)
