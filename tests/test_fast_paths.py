"""The hot paths written out on floats agree with the general implementations.

The controller's state transformation uses order-2 derivative rules on floats instead of
the ``Jet`` objects of ``tests/jets.py`` (for speed); here it is compared with the same
transformation written with jets (an independent implementation of the derivative
rules, itself checked against sympy in ``test_feedforward.py``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import jets
from cranefmu.runtime.control.feedforward import state_transformation
from cranefmu.runtime.trajectory import REFERENCE_PATH, Trajectory
from jets import Jet

G = 9.81


def _jet_state_transformation(ref: dict[str, float], g: float) -> np.ndarray:
    """The exact 3-D transformation with jet arithmetic, rows x_k, y_k, l, phi_x, phi_y."""
    def jet(*d: float) -> Jet:
        return Jet.from_derivatives(list(d), order=2)

    x = jet(ref["x_ref"], ref["x_ref_d1"], ref["x_ref_d2"])
    y = jet(ref["y_ref"], ref["y_ref_d1"], ref["y_ref_d2"])
    z = jet(ref["z_ref"], ref["z_ref_d1"], ref["z_ref_d2"])
    ax = jet(ref["x_ref_d2"], ref["x_ref_d3"], ref["x_ref_d4"])
    ay = jet(ref["y_ref_d2"], ref["y_ref_d3"], ref["y_ref_d4"])
    azg = jet(ref["z_ref_d2"] + g, ref["z_ref_d3"], ref["z_ref_d4"])
    depth = -z
    norm = jets.sqrt(ax * ax + ay * ay + azg * azg)
    out = (x + depth * ax / azg, y + depth * ay / azg, depth * norm / azg,
           jets.atan(-ax / azg), jets.asin(-ay / norm))
    return np.array([j.derivatives(2) for j in out])


def _rows(ds) -> np.ndarray:
    return np.array([[q.d0, q.d1, q.d2] for q in (ds.x_k, ds.y_k, ds.l, ds.phi_x, ds.phi_y)])


def test_state_transformation_equals_the_jet_form_along_the_reference_path() -> None:
    traj = Trajectory.from_path(REFERENCE_PATH)
    moving = 0
    for t in np.linspace(0.0, 28.0, 561):
        ref = traj.evaluate(float(t))
        fast = _rows(state_transformation(ref, G))
        slow = _jet_state_transformation(ref, G)
        scale = np.maximum(np.abs(slow), 1.0)
        np.testing.assert_allclose(fast, slow, rtol=0.0, atol=1e-13 * scale.max())
        moving += abs(ref["x_ref_d1"]) > 1e-3
    assert moving > 100  # the comparison covered motion, not only holds


@pytest.mark.parametrize("seed", range(20))
def test_state_transformation_equals_the_jet_form_for_large_random_derivatives(
        seed: int) -> None:
    """Accelerations up to ~0.5 g and large jerk/snap: every rule term matters."""
    rng = np.random.default_rng(seed)
    ref = {f"{a}_ref{s}": float(rng.normal(0.0, sd))
           for a in "xyz" for s, sd in (("", 3.0), ("_d1", 1.0), ("_d2", 3.0), ("_d3", 10.0),
                                        ("_d4", 50.0))}
    ref["z_ref"] = -abs(ref["z_ref"]) - 0.5
    fast = _rows(state_transformation(ref, G))
    slow = _jet_state_transformation(ref, G)
    np.testing.assert_allclose(fast, slow, rtol=1e-12, atol=1e-12)
    assert math.isfinite(fast.sum())


# -- FMI binding: get_real/set_real fast paths ------------------------------------------

def _slave(cls):
    import tempfile
    return cls(instance_name="fast", resources=tempfile.mkdtemp(), visible=False, logger=None)


def test_get_set_real_fast_paths_match_pythonfmu_getters_and_setters() -> None:
    """After initialisation every Real reads as pythonfmu's own getter reads it, inputs
    write like its setters, and parameters still go through the checked setter."""
    from pythonfmu import Fmi2Slave

    from cranefmu.runtime.errors import ParameterError
    from cranefmu.runtime.fmus import fmu_class

    CranePlant = fmu_class("CranePlant")

    s = _slave(CranePlant)
    vr = {v.name: k for k, v in s.vars.items()}
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    s.set_real([vr["phi_y0"], vr["l_rope0"]], [0.1, 3.0])
    # Before initialisation outputs follow the parameters set so far (generic getter path).
    assert s.get_real([vr["l_rope"]]) == [3.0]
    s.exit_initialization_mode()
    s.set_real([vr["F_trolley"], vr["v_hoist_ref"]], [1500.0, 0.05])
    assert s.do_step(0.0, 1e-3)
    reals = sorted(vr.values())
    reals = [k for k in reals if type(s.vars[k]).__name__ == "Real"]
    assert s.get_real(reals) == Fmi2Slave.get_real(s, reals)
    assert s.get_real([vr["F_trolley"], vr["phi_y0"]]) == [1500.0, 0.1]
    # A fixed parameter is still refused after initialisation, and nothing else changes.
    with pytest.raises(ParameterError, match="m_load"):
        s.set_real([vr["m_load"]], [3000.0])
    assert s.get_real([vr["m_load"]]) == [2100.0]


def test_get_real_of_a_string_variable_is_still_a_type_error() -> None:
    from cranefmu.runtime.fmus import fmu_class

    CraneTrajectory = fmu_class("CraneTrajectory")

    s = _slave(CraneTrajectory)
    vr = {v.name: k for k, v in s.vars.items()}
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    with pytest.raises(TypeError, match="not of type Real"):
        s.get_real([vr["x_ref"], vr["path"]])
    with pytest.raises(TypeError, match="not of type Real"):
        s.set_real([vr["path"]], [1.0])
