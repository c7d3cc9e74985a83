"""docs/interface.md is generated from the FMUs' own tables and must match them."""

from __future__ import annotations

from pathlib import Path

from cranefmu.build import FMU_MODULES
from cranefmu.tools.docs import render

DOC = Path(__file__).resolve().parents[1] / "docs" / "interface.md"


def test_interface_reference_is_up_to_date() -> None:
    assert DOC.read_text() == render(), (
        "docs/interface.md is out of date: run `python -m cranefmu.tools.docs`"
    )


def test_reference_lists_every_fmu_and_contract_variable() -> None:
    text = render()
    for name in FMU_MODULES:
        assert f"## {name}.fmu" in text
    for var in ("F_trolley", "v_hoist_ref", "x_bridge_left", "F_rope", "m_load_hat",
                "z_ref_d4", "F_ref"):
        assert f"`{var}`" in text
