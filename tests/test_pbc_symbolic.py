"""The IDA-PBC law against the paper's derivation, redone symbolically (sympy).

Independent of :mod:`cranefmu.runtime.control.pbc`: the expected values are computed here from the
definitions (eqs. 2-14 and the chosen V_d of eqs. 16/19), then compared with the module's
numerical functions at random points.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from cranefmu.runtime.control.pbc import AxisModel, PbcGains, design_quantities, u_di, u_ev, u_pbc

m_k, m_l, l, g = sp.symbols("m_k m_l l_s g", positive=True)
a1, a2, a3, K, Kd = sp.symbols("a1 a2 a3 K K_d", real=True)
q1, q2, q1d, q2d, dq1, dq2 = sp.symbols("q1 q2 q1d q2d dq1 dq2", real=True)

M = sp.Matrix([[m_l + m_k, m_l * l], [m_l * l, m_l * l**2]])  # eq. (13)
Md = sp.Matrix([[a1, a2], [a2, a3]])  # eq. (14)
G = sp.Matrix([1, 0])
G_perp = sp.Matrix([[0, 1]])
G_plus = (G.T * G).inv() * G.T
V = -m_l * g * l * sp.cos(q2)
P = m_l**2 * g * l**3 * m_k / (a2 * m_l * l - a3 * (m_l + m_k))  # eq. (16)
gamma = (a3 * (m_k + m_l) - a2 * m_l * l) / (l * m_l * (a3 - a2 * l))  # eq. (16)
s_err = (q2 - q2d) + gamma * (q1 - q1d)
Vd = P * sp.cos(q2) + K / 2 * s_err**2  # eqs. (16), (19)
q = sp.Matrix([q1, q2])
dq = sp.Matrix([dq1, dq2])


def grad(f: sp.Expr) -> sp.Matrix:
    return sp.Matrix([sp.diff(f, v) for v in q])


def zero(expr: sp.Expr) -> bool:
    # Every identity here is rational in the symbols and in sin q2, cos q2: cancel suffices.
    return sp.cancel(sp.together(expr)) == 0


def test_vd_solves_matching_condition_11() -> None:
    lhs = (G_perp * (grad(V) - Md * M.inv() * grad(Vd)))[0]
    assert zero(lhs)
    # Eq. (16): any Gamma = f(q2 + gamma q1) solves it, not only the quadratic of eq. (19).
    f = sp.Function("f")
    vd_generic = P * sp.cos(q2) + f(q2 + gamma * q1)
    lhs = (G_perp * (grad(V) - Md * M.inv() * grad(vd_generic)))[0]
    derivs = lhs.atoms(sp.Subs)
    assert len(derivs) == 1  # f'(q2 + gamma q1), the same in both partial derivatives
    assert zero(lhs.subs(derivs.pop(), sp.Symbol("fprime")))


def test_eq23_as_printed_is_damping_injection_6() -> None:
    definition = -Kd * (G.T * Md.inv() * M * dq)[0]  # eq. (6), p = M_lin q'
    den = a1 * a3 - a2**2
    printed = -Kd * (((m_l + m_k) * dq1 + m_l * l * dq2) * a3 / den
                     - (m_l * l * dq1 + m_l * l**2 * dq2) * a2 / den)
    assert zero(printed - definition)


def test_eq15_is_condition_11_written_out() -> None:
    # (15): (a2/m_k - a3/(l m_k)) dVd/dq1 + (a3 (m_l+m_k)/(l^2 m_l m_k) - a2/(l m_k)) dVd/dq2
    #       = m_l g l sin q2, for every V_d (here a generic function).
    f = sp.Function("f")(q1, q2)
    eq15 = ((a2 / m_k - a3 / (l * m_k)) * sp.diff(f, q1)
            + (a3 * (m_l + m_k) / (l**2 * m_l * m_k) - a2 / (l * m_k)) * sp.diff(f, q2)
            - m_l * g * l * sp.sin(q2))
    cond11 = (G_perp * (grad(V) - Md * M.inv() * grad(f)))[0]
    assert zero(eq15 + cond11)


def test_eq22_as_printed_equals_definition_and_eq20_typo() -> None:
    definition = (G_plus * (grad(V) - Md * M.inv() * grad(Vd)))[0]
    sg = s_err
    printed = (K * gamma * sg * (a2 / (l * m_k) - a1 / m_k)
               + (a1 / (l * m_k) - a2 * (m_l + m_k) / (m_l * l**2 * m_k))
               * (K * sg - m_l**2 * g * l**3 * m_k * sp.sin(q2)
                  / (a2 * m_l * l - a3 * (m_l + m_k))))
    assert zero(printed - definition)
    # Eq. (20), second row: the gradient of Gamma (eq. 19) w.r.t. q2 is K (q~2 + gamma q~1);
    # the printed K (q~2 + q~1) is a typo (differs whenever gamma != 1).
    gamma_fn = K / 2 * s_err**2
    assert zero(sp.diff(gamma_fn, q2) - K * s_err)
    typo = K * ((q2 - q2d) + (q1 - q1d))
    assert not zero(sp.diff(gamma_fn, q2) - typo)


def test_hessian_21() -> None:
    hess = sp.hessian(Vd, (q1, q2)).subs({q1: q1d, q2: q2d})
    expected = sp.Matrix([[K * gamma**2, K * gamma],
                          [K * gamma, K - m_l**2 * m_k * g * l**3 * sp.cos(q2d)
                           / (a2 * m_l * l - a3 * (m_l + m_k))]])
    assert all(zero(e) for e in (hess - expected))


@pytest.mark.slow
def test_closed_loop_energy_decreases_by_injected_damping() -> None:
    # Design model (13) with V and u = u_ev + u_di, constant set point q_d:
    # dH_d/dt = -K_d (G^T M_d^-1 p)^2 exactly (the passive output of eq. 6).
    p = M * dq
    y = (G.T * Md.inv() * p)[0]
    u = (G_plus * (grad(V) - Md * M.inv() * grad(Vd)))[0] - Kd * y
    ddq = M.inv() * (G * u - grad(V))
    Hd = (p.T * Md.inv() * p)[0] / 2 + Vd
    dHd = (sum(sp.diff(Hd, v) * dv for v, dv in zip(q, dq, strict=True))
           + sum(sp.diff(Hd, dv) * a for dv, a in zip(dq, ddq, strict=True)))
    assert zero(dHd + Kd * y**2)


def _random_design(rng: np.random.Generator) -> tuple[AxisModel, PbcGains]:
    model = AxisModel(m_k=float(rng.uniform(800, 7000)), m_l=float(rng.uniform(100, 5100)),
                      l_s=float(rng.uniform(0.5, 5.0)), g=9.81)
    # Any M_d > 0 with a3 > a2 l_s, P < 0: the formulas are identities, conditions or not.
    a3v = float(rng.uniform(0.5, 2.0)) * model.m_l * model.l_s**2
    a2v = float(rng.uniform(-1.0, 0.9)) * a3v / model.l_s
    a1v = (a2v**2 / a3v) * float(rng.uniform(1.1, 5.0)) + float(rng.uniform(1.0, 100.0))
    gains = PbcGains(a1=a1v, a2=a2v, a3=a3v, K=float(rng.uniform(1e2, 1e6)),
                     Kd=float(rng.uniform(1e2, 1e6)))
    return model, gains


@pytest.mark.parametrize("seed", range(4))
def test_numerical_law_equals_symbolic_definition(seed: int) -> None:
    rng = np.random.default_rng(seed)
    syms = (m_k, m_l, l, g, a1, a2, a3, K, Kd, q1, q2, q1d, q2d, dq1, dq2)
    ev_def = sp.lambdify(syms, (G_plus * (grad(V) - Md * M.inv() * grad(Vd)))[0])
    di_def = sp.lambdify(syms, -Kd * (G.T * Md.inv() * M * dq)[0])
    gamma_def = sp.lambdify(syms, gamma)
    p_def = sp.lambdify(syms, P)
    for _ in range(20):
        model, gains = _random_design(rng)
        x = rng.uniform([-5, -0.3, -2, -0.5, -5, -0.3], [5, 0.3, 2, 0.5, 5, 0.3])
        args = (model.m_k, model.m_l, model.l_s, model.g, gains.a1, gains.a2, gains.a3,
                gains.K, gains.Kd, x[0], x[1], x[4], x[5], x[2], x[3])
        want_ev = ev_def(*args)
        want_di = di_def(*args)
        scale = abs(want_ev) + abs(want_di) + 1.0
        assert u_ev(model, gains, x[0], x[1], x[4], x[5]) == pytest.approx(want_ev, rel=1e-9,
                                                                          abs=1e-9 * scale)
        assert u_di(model, gains, x[2], x[3]) == pytest.approx(want_di, rel=1e-9)
        assert u_pbc(model, gains, x[0], x[1], x[2], x[3], x[4], x[5]) == pytest.approx(
            want_ev + want_di, rel=1e-9, abs=1e-9 * scale)
        d = design_quantities(model, gains)
        assert d["gamma"] == pytest.approx(gamma_def(*args), rel=1e-12)
        assert d["P"] == pytest.approx(p_def(*args), rel=1e-12)
