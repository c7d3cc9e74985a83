"""A small parser of unit strings into SI base-unit exponents (for ``UnitDefinitions``).

``N/(m/s)`` -> kg s⁻¹, ``m/s²`` -> m s⁻², ``deg`` -> rad with factor π/180: FMI 2.0's
``BaseUnit`` takes the exponents of kg, m, s, A, K, mol, cd, rad and
``value_SI = factor * value + offset``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

#: SI base units as FMI 2.0 ``BaseUnit`` attributes (rad is a base unit there).
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


@dataclass(frozen=True)
class Dimension:
    """A unit as SI base-unit exponents and a factor: value_SI = factor * value + offset."""

    exponents: tuple[int, ...] = (0,) * len(BASE_UNITS)
    factor: float = 1.0
    offset: float = 0.0

    def __mul__(self, other: Dimension) -> Dimension:
        return Dimension(tuple(a + b for a, b in zip(self.exponents, other.exponents, strict=True)),
                         self.factor * other.factor)

    def __truediv__(self, other: Dimension) -> Dimension:
        return self * other ** -1

    def __pow__(self, n: int) -> Dimension:
        return Dimension(tuple(a * n for a in self.exponents), self.factor ** n)

    def base_unit_attrib(self) -> dict[str, str]:
        """Attributes of the ``<BaseUnit>`` element (zero exponents and factor 1 omitted)."""
        attrib = {b: str(e) for b, e in zip(BASE_UNITS, self.exponents, strict=True) if e}
        if self.factor != 1.0:
            attrib["factor"] = repr(self.factor)
        if self.offset != 0.0:
            attrib["offset"] = repr(self.offset)
        return attrib


def _base(symbol: str, factor: float = 1.0) -> Dimension:
    exps = [0] * len(BASE_UNITS)
    exps[BASE_UNITS.index(symbol)] = 1
    return Dimension(tuple(exps), factor)


_KG, _M, _S, _A, _K, _RAD = (_base(b) for b in ("kg", "m", "s", "A", "K", "rad"))
_N = _KG * _M / _S ** 2
_J = _N * _M
_W = _J / _S
_ONE = Dimension()
#: Unit symbols the parser knows.
UNIT_SYMBOLS: dict[str, Dimension] = {
    "1": _ONE, "kg": _KG, "g": _base("kg", 1e-3), "t": _base("kg", 1e3),
    "m": _M, "mm": _base("m", 1e-3), "cm": _base("m", 1e-2), "km": _base("m", 1e3),
    "s": _S, "ms": _base("s", 1e-3), "min": _base("s", 60.0), "h": _base("s", 3600.0),
    "A": _A, "K": _K, "mol": _base("mol"), "cd": _base("cd"),
    "rad": _RAD, "deg": _base("rad", math.pi / 180.0), "sr": _ONE,
    "N": _N, "kN": _N * Dimension(factor=1e3), "J": _J, "W": _W, "kW": _W * Dimension(factor=1e3),
    "Pa": _N / _M ** 2, "Hz": _S ** -1, "V": _W / _A, "Ohm": _W / _A ** 2,
    "rpm": _RAD / _S * Dimension(factor=2 * math.pi / 60.0), "%": Dimension(factor=0.01),
}
_SUPERSCRIPTS = str.maketrans("⁰¹²³⁴⁵⁶⁷⁸⁹⁻", "0123456789-")
_TOKEN = re.compile(r"\s*(?:(?P<num>-?\d+)|(?P<sym>[A-Za-z%]+)|(?P<op>[*·/()^]))")


def parse_unit(text: str) -> Dimension:
    """Parse a unit such as ``N/(m/s)``, ``m/s²``, ``m/s^2``, ``m/s2``, ``N*m/rad``, ``1/s``, ``1``.

    Grammar: ``expr = term (("*" | "·" | " " | "/") term)*``,
    ``term = (symbol | "1" | "(" expr ")") ["^" int | superscript int]``; ``/`` divides by
    the next term only (``J/kg/K`` = J kg⁻¹ K⁻¹).

    Raises:
        ValueError: An unknown symbol or a malformed expression (message names both).
    """
    # Superscript exponents become "^n" so that one tokenizer handles both spellings, and
    # blanks between two operands mean multiplication ("N m").
    src = re.sub(r"([⁻]?[⁰¹²³⁴⁵⁶⁷⁸⁹]+)",
                 lambda g: "^" + g.group(1).translate(_SUPERSCRIPTS), text.strip())
    src = re.sub(r"(?<=[A-Za-z)])(-?\d+)", r"^\1", src)  # "m/s2" means m/s^2
    src = re.sub(r"(?<=[\w%)])\s+(?=[\w%(])", "*", src)
    tokens: list[tuple[str, str]] = []
    pos = 0
    while pos < len(src):
        t = _TOKEN.match(src, pos)
        if t is None:
            if src[pos:].strip() == "":
                break
            raise ValueError(f"unit {text!r}: cannot read {src[pos:]!r}")
        kind = t.lastgroup or ""
        tokens.append((kind, t.group(kind)))
        pos = t.end()
    i = 0

    def peek() -> tuple[str, str] | None:
        return tokens[i] if i < len(tokens) else None

    def term() -> Dimension:
        nonlocal i
        tok = peek()
        if tok is None:
            raise ValueError(f"unit {text!r}: expression ends early")
        if tok == ("op", "("):
            i += 1
            d = expr()
            if peek() != ("op", ")"):
                raise ValueError(f"unit {text!r}: missing ')'")
            i += 1
        elif tok[0] == "sym" or tok == ("num", "1"):
            i += 1
            if tok[1] not in UNIT_SYMBOLS:
                raise ValueError(f"unit {text!r}: unknown symbol {tok[1]!r}; known: "
                                 f"{', '.join(UNIT_SYMBOLS)}")
            d = UNIT_SYMBOLS[tok[1]]
        else:
            raise ValueError(f"unit {text!r}: unexpected {tok[1]!r}")
        if peek() == ("op", "^"):
            i += 1
            n = peek()
            if n is None or n[0] != "num":
                raise ValueError(f"unit {text!r}: '^' needs an integer exponent")
            i += 1
            d = d ** int(n[1])
        return d

    def expr() -> Dimension:
        nonlocal i
        d = term()
        while (tok := peek()) is not None and tok[0] == "op" and tok[1] in "*·/":
            i += 1
            d = d / term() if tok[1] == "/" else d * term()
        return d

    if not tokens:
        raise ValueError(f"unit {text!r} is empty; use '1' for dimensionless")
    result = expr()
    if i != len(tokens):
        raise ValueError(f"unit {text!r}: unexpected {tokens[i][1]!r}")
    return result
