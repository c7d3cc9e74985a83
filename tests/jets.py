"""Truncated Taylor ("jet") arithmetic: a value together with its time derivatives.

A :class:`Jet` of order ``N`` holds the Taylor coefficients ``c_k = f^(k)(t0) / k!`` for
``k = 0..N`` of a smooth function ``f(t)`` at one instant. Arithmetic on jets propagates
the coefficients exactly (Leibniz rule as a Cauchy product, recurrences for ÷, sqrt,
asin, atan), so the derivatives of a composite expression such as the flat-output state
transformation (paper eq. 24, exact 3-D form) are obtained without differentiating it by
hand. Coefficients of an input that are not known (e.g. the 5th and 6th derivative of the
load position inside the load acceleration) are set to zero; then only the derivatives
of the result up to the order that depends on known input coefficients are exact, which
the caller accounts for.

Only the standard library is used: a jet of order 4 is five floats, and plain-Python
lists are faster than numpy arrays at that size.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

#: Default order (the trajectory planner delivers the load position up to its 4th derivative).
ORDER = 4


class Jet:
    """Value and derivatives of a scalar function of time up to a fixed order.

    Args:
        coeffs: Taylor coefficients ``c_0 … c_N`` (``c_k = f^(k)/k!``, unit of f per s^k).
    """

    __slots__ = ("c",)

    def __init__(self, coeffs: Sequence[float]) -> None:
        self.c = [float(v) for v in coeffs]

    @classmethod
    def _raw(cls, coeffs: list[float]) -> Jet:
        # Internal results are already lists of floats: skip the conversion (hot path).
        j = cls.__new__(cls)
        j.c = coeffs
        return j

    # -- construction / read-out ------------------------------------------------------

    @classmethod
    def from_derivatives(cls, derivs: Sequence[float], order: int = ORDER) -> Jet:
        """Jet from ``[f, f', f'', …]``; missing higher derivatives are taken as zero."""
        c = [0.0] * (order + 1)
        fact = 1.0
        for k, d in enumerate(derivs[: order + 1]):
            if k > 0:
                fact *= k
            c[k] = float(d) / fact
        return cls(c)

    @classmethod
    def constant(cls, value: float, order: int = ORDER) -> Jet:
        """Jet of a constant."""
        return cls([float(value)] + [0.0] * order)

    @property
    def order(self) -> int:
        """Highest derivative order held."""
        return len(self.c) - 1

    def derivatives(self, n: int | None = None) -> list[float]:
        """``[f, f', …, f^(n)]`` (all held orders if ``n`` is None)."""
        n = self.order if n is None else n
        out = []
        fact = 1.0
        for k in range(n + 1):
            if k > 0:
                fact *= k
            out.append(self.c[k] * fact)
        return out

    def __repr__(self) -> str:
        return f"Jet(derivatives={self.derivatives()})"

    # -- helpers ------------------------------------------------------------------------

    def _coerce(self, other: Jet | float) -> Jet:
        if isinstance(other, Jet):
            if len(other.c) != len(self.c):
                raise ValueError(f"jet orders differ: {self.order} and {other.order}")
            return other
        return Jet._raw([float(other)] + [0.0] * self.order)

    def _deriv_coeffs(self) -> list[float]:
        """Taylor coefficients of f' (one order lower)."""
        return [(k + 1) * self.c[k + 1] for k in range(self.order)]

    @staticmethod
    def _integrate(value0: float, dcoeffs: Sequence[float]) -> Jet:
        """Jet of g with g(t0) = value0 and g' given by its Taylor coefficients."""
        return Jet([value0] + [dcoeffs[k] / (k + 1) for k in range(len(dcoeffs))])

    @staticmethod
    def _mul_coeffs(a: Sequence[float], b: Sequence[float], n: int) -> list[float]:
        out = []
        for k in range(n):
            acc = 0.0
            for j in range(k + 1):
                acc += a[j] * b[k - j]
            out.append(acc)
        return out

    @staticmethod
    def _div_coeffs(a: Sequence[float], b: Sequence[float], n: int) -> list[float]:
        b0 = b[0]
        if b0 == 0.0:
            raise ZeroDivisionError("jet division by a jet with zero value")
        c: list[float] = []
        for k in range(n):
            acc = a[k]
            for j in range(1, k + 1):
                acc -= b[j] * c[k - j]
            c.append(acc / b0)
        return c

    # -- arithmetic ---------------------------------------------------------------------

    def __add__(self, other: Jet | float) -> Jet:
        o = self._coerce(other)
        return Jet._raw([a + b for a, b in zip(self.c, o.c, strict=True)])

    __radd__ = __add__

    def __sub__(self, other: Jet | float) -> Jet:
        o = self._coerce(other)
        return Jet._raw([a - b for a, b in zip(self.c, o.c, strict=True)])

    def __rsub__(self, other: float) -> Jet:
        return self._coerce(other) - self

    def __neg__(self) -> Jet:
        return Jet._raw([-a for a in self.c])

    def __mul__(self, other: Jet | float) -> Jet:
        if not isinstance(other, Jet):
            s = float(other)
            return Jet._raw([a * s for a in self.c])
        o = self._coerce(other)
        return Jet._raw(self._mul_coeffs(self.c, o.c, len(self.c)))

    __rmul__ = __mul__

    def __truediv__(self, other: Jet | float) -> Jet:
        if not isinstance(other, Jet):
            s = float(other)
            return Jet._raw([a / s for a in self.c])
        o = self._coerce(other)
        return Jet._raw(self._div_coeffs(self.c, o.c, len(self.c)))

    def __rtruediv__(self, other: float) -> Jet:
        return self._coerce(other) / self


def sqrt(a: Jet) -> Jet:
    """sqrt of a jet: ``s_k = (a_k − Σ_{j=1}^{k−1} s_j s_{k−j}) / (2 s_0)``; needs a > 0."""
    if a.c[0] <= 0.0:
        raise ValueError(f"jet sqrt of a non-positive value {a.c[0]!r}")
    s = [math.sqrt(a.c[0])]
    for k in range(1, len(a.c)):
        s.append((a.c[k] - sum(s[j] * s[k - j] for j in range(1, k))) / (2.0 * s[0]))
    return Jet(s)


def asin(a: Jet) -> Jet:
    """asin of a jet via ``asin(a)' = a' / sqrt(1 − a²)``; needs |a| < 1."""
    if not -1.0 < a.c[0] < 1.0:
        raise ValueError(f"jet asin of {a.c[0]!r} outside (-1, 1)")
    n = a.order
    w = sqrt(1.0 - a * a)
    return Jet._integrate(math.asin(a.c[0]), Jet._div_coeffs(a._deriv_coeffs(), w.c, n))


def atan(a: Jet) -> Jet:
    """atan of a jet via ``atan(a)' = a' / (1 + a²)``."""
    n = a.order
    den = 1.0 + a * a
    return Jet._integrate(math.atan(a.c[0]), Jet._div_coeffs(a._deriv_coeffs(), den.c, n))
