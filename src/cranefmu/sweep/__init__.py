"""Parameter sweeps of a scenario: grids and seeded Monte Carlo samples (``cranefmu sweep``).

``spec`` reads the sweep file (format in its docstring) and expands the variants;
``mapping`` maps variables onto FMU parameters of the base scenario; ``runner`` runs the
variants locally or on Dask and resumes; ``report`` writes the table, plots and summary.
"""

from .mapping import BaseInfo, base_value, inspect_base, variant_parameters
from .report import SweepOutcome, summary, variable_units, write_plots, write_table
from .runner import RESULTS_CSV, RESULTS_JSONL, make_tasks, read_records, run_sweep, run_variant
from .spec import (
    DERIVED_VARIABLES,
    RandomVar,
    SweepFileError,
    SweepSpec,
    Variant,
    expand_variants,
    load_sweep,
)

__all__ = [
    "DERIVED_VARIABLES", "RESULTS_CSV", "RESULTS_JSONL", "BaseInfo", "RandomVar",
    "SweepFileError", "SweepOutcome", "SweepSpec", "Variant", "base_value", "expand_variants",
    "inspect_base", "load_sweep", "make_tasks", "read_records", "run_sweep", "run_variant",
    "summary", "variable_units", "variant_parameters", "write_plots", "write_table",
]
