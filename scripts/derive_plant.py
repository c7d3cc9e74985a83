"""Development-time derivation of the crane plant's equations of motion with sympy.

Builds the Lagrangian of the model described in :mod:`cranefmu.runtime.plant` (bridge rod with
two drives, trolley, 3-D pendulum with a driven rope length ``l(t)``), derives Lagrange's
equations ``d/dt ∂T/∂q̇ − ∂T/∂q + ∂V/∂q = Q`` and compares the resulting accelerations and
the rope force with the hand-written numeric code of ``CranePlantModel`` at random states.
The runtime never needs sympy; ``tests/test_plant_physics.py`` reuses :func:`derive`.

Run: ``.venv/bin/python scripts/derive_plant.py``
"""

from __future__ import annotations

from collections.abc import Callable

import sympy as sp


def derive() -> tuple[Callable, Callable]:
    """Return ``(qdd_fn, tension_fn)`` from a sympy Lagrange derivation.

    Both take ``(q[5], qd[5], l, ld, ldd, Fr, Fl, Ft, m_b, m_t, m_l, L, g)`` (SI units) and
    return the generalised accelerations [x_br, x_bl, y, φx, φy] and the rope force [N];
    forces here are the net generalised forces (friction already subtracted).
    """
    t = sp.symbols("t")
    m_b, m_t, m_l, L, g = sp.symbols("m_b m_t m_l L g", positive=True)
    Fr, Fl, Ft = sp.symbols("Fr Fl Ft")
    names = ["xr", "xl", "y", "px", "py"]
    qf = [sp.Function(n)(t) for n in names]
    lf = sp.Function("l")(t)
    xr, xl, y, px, py = qf
    # Bridge: uniform rod, x(s) = xr + (xl - xr)(1/2 + s/L): KE = m_b/2 (xc'^2 + xd'^2/12)
    xc = (xr + xl) / 2
    xd = xl - xr
    T_b = m_b / 2 * (sp.diff(xc, t) ** 2 + sp.diff(xd, t) ** 2 / 12)
    xt = xr + (xl - xr) * (sp.Rational(1, 2) + y / L)  # eq. (26)
    T_t = m_t / 2 * (sp.diff(xt, t) ** 2 + sp.diff(y, t) ** 2)
    e = sp.Matrix([sp.sin(px) * sp.cos(py), sp.sin(py), -sp.cos(px) * sp.cos(py)])
    r_l = sp.Matrix([xt, y, 0]) + lf * e
    v_l = r_l.diff(t)
    T_l = m_l / 2 * (v_l.T * v_l)[0]
    V = m_l * g * r_l[2]
    Lag = T_b + T_t + T_l - V
    Q = [Fr, Fl, Ft, 0, 0]
    eqs = [sp.diff(sp.diff(Lag, sp.diff(qi, t)), t) - sp.diff(Lag, qi) - Qi
           for qi, Qi in zip(qf, Q, strict=True)]

    # Replace functions by plain symbols.
    qs = sp.symbols("xr xl y px py")
    qds = sp.symbols("vr vl vy wx wy")
    qdds = sp.symbols("ar al ay ax2 ay2")
    ls, lds, ldds = sp.symbols("l ld ldd")
    subs = {}
    for f, s0, s1, s2 in zip(qf, qs, qds, qdds, strict=True):
        subs[sp.diff(f, t, 2)] = s2
        subs[sp.diff(f, t)] = s1
        subs[f] = s0
    subs[sp.diff(lf, t, 2)] = ldds
    subs[sp.diff(lf, t)] = lds
    subs[lf] = ls

    def plain(expr: sp.Expr) -> sp.Expr:
        # Highest derivatives first, so that f(t) is not replaced inside Derivative(f, t).
        for k in sorted(subs, key=lambda k: -(k.derivative_count if k.is_Derivative else 0)):
            expr = expr.subs(k, subs[k])
        return expr

    eqs_s = [sp.expand(plain(eq)) for eq in eqs]
    M = sp.Matrix([[sp.diff(eq, a) for a in qdds] for eq in eqs_s])
    rhs = -sp.Matrix([eq.subs({a: 0 for a in qdds}) for eq in eqs_s])
    # Rope force from the load's Newton equation: T = m_l (g_vec - a_l) . e
    a_l = plain(r_l.diff(t, 2))
    e_s = plain(e)
    tension = m_l * ((sp.Matrix([0, 0, -g]) - a_l).T * e_s)[0]

    args = (*qs, *qds, ls, lds, ldds, Fr, Fl, Ft, m_b, m_t, m_l, L, g)
    M_fn = sp.lambdify(args, M, "numpy")
    rhs_fn = sp.lambdify(args, rhs, "numpy")
    T_fn = sp.lambdify((*args, *qdds), tension, "numpy")

    import numpy as np

    def qdd_fn(q, qd, l, ld, ldd, Fr_, Fl_, Ft_, mb, mt, ml, Lb, gg):
        a = (*q, *qd, l, ld, ldd, Fr_, Fl_, Ft_, mb, mt, ml, Lb, gg)
        return np.linalg.solve(np.array(M_fn(*a), float), np.array(rhs_fn(*a), float).ravel())

    def tension_fn(q, qd, l, ld, ldd, Fr_, Fl_, Ft_, mb, mt, ml, Lb, gg):
        acc = qdd_fn(q, qd, l, ld, ldd, Fr_, Fl_, Ft_, mb, mt, ml, Lb, gg)
        return float(T_fn(*q, *qd, l, ld, ldd, Fr_, Fl_, Ft_, mb, mt, ml, Lb, gg, *acc))

    return qdd_fn, tension_fn


def main() -> None:
    import numpy as np

    from cranefmu.runtime.plant import CranePlantModel

    qdd_fn, tension_fn = derive()
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(20):
        plant = CranePlantModel(friction_scale=0.0, m_load=float(rng.uniform(100, 5100)))
        q = [4.0 + rng.uniform(-0.01, 0.01), 4.0 + rng.uniform(-0.01, 0.01),
             rng.uniform(-4, 4), rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5)]
        qd = list(rng.uniform(-1, 1, 5))
        l, ld, v_cmd = rng.uniform(0.5, 5), rng.uniform(-0.4, 0.4), rng.uniform(-0.5, 0.5)
        F = list(rng.uniform(-2e4, 2e4, 3))
        x = [*q, *qd, l, ld]
        dx = plant._deriv(x, F[1], F[2], F[0], v_cmd, want_tension=True)
        ldd = dx[11]
        ref = qdd_fn(q, qd, l, ld, ldd, F[1], F[2], F[0], plant.m_b, plant.m_t, plant.m_l,
                     plant.L, plant.g)
        Tref = tension_fn(q, qd, l, ld, ldd, F[1], F[2], F[0], plant.m_b, plant.m_t,
                          plant.m_l, plant.L, plant.g)
        err = max(np.max(np.abs(np.array(dx[5:10]) - ref) / (1 + np.abs(ref))),
                  abs(dx[12] - Tref) / abs(Tref))
        worst = max(worst, err)
    print(f"largest relative difference hand-written vs sympy (20 random states): {worst:.3g}")


if __name__ == "__main__":
    main()
