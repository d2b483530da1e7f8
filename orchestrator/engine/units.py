"""Unit strings to SI base units: the one parser of the FMU shell, the SSP writer and pre-flight.

Standard library only: ``phri-cosim build`` copies this file into each Python FMU beside
the shell (``resources/<unique>_units.py``), which uses it to write the
modelDescription's ``UnitDefinitions``.

Syntax, the unit grammar of FMI 2.0 section 2.2.2 (from Modelica's, Modelica Language
Specification section 19.1)::

    unit_expression   = unit_numerator [ "/" unit_denominator ]
    unit_numerator    = "1" | unit_factors | "(" unit_expression ")"
    unit_denominator  = unit_factor | "(" unit_expression ")"
    unit_factors      = unit_factor [ "." unit_factors ]
    unit_factor       = unit_operand [ unit_exponent ]
    unit_exponent     = [ "+" | "-" ] integer
    unit_operand      = unit_symbol | unit_prefix unit_symbol

so ``"1"``, ``"1/s"``, ``"N.s/m"``, ``"m2/s2"``, ``"kg.m/s2"``, ``"m/(s.N)"``, ``"mm"``,
``"rad/s"`` and ``"degC"`` all parse. A unit is its exponents of the FMI 2.0 base
units (kg, m, s, A, K, mol, cd, rad), a factor and an offset: value in SI =
factor * value + offset (FMI 2.0 ``BaseUnit``; SSP 1.0 ``ssc:BaseUnit`` is the same).
"""

import math
import re
from collections import namedtuple

BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")  # FMI 2.0 / SSP 1.0 BaseUnit exponents

# symbol -> (exponents, factor[, offset]); "g" carries factor 1e-3 so that "mg" works
_SYMBOLS = {
    "m": ({"m": 1}, 1.0), "s": ({"s": 1}, 1.0), "g": ({"kg": 1}, 1e-3),
    "kg": ({"kg": 1}, 1.0), "A": ({"A": 1}, 1.0), "K": ({"K": 1}, 1.0),
    "mol": ({"mol": 1}, 1.0), "cd": ({"cd": 1}, 1.0), "rad": ({"rad": 1}, 1.0),
    "sr": ({}, 1.0),
    "N": ({"kg": 1, "m": 1, "s": -2}, 1.0),
    "J": ({"kg": 1, "m": 2, "s": -2}, 1.0),
    "W": ({"kg": 1, "m": 2, "s": -3}, 1.0),
    "Pa": ({"kg": 1, "m": -1, "s": -2}, 1.0),
    "Hz": ({"s": -1}, 1.0),
    "C": ({"A": 1, "s": 1}, 1.0),
    "V": ({"kg": 1, "m": 2, "s": -3, "A": -1}, 1.0),
    "Ohm": ({"kg": 1, "m": 2, "s": -3, "A": -2}, 1.0),
    "F": ({"kg": -1, "m": -2, "s": 4, "A": 2}, 1.0),
    "S": ({"kg": -1, "m": -2, "s": 3, "A": 2}, 1.0),
    "Wb": ({"kg": 1, "m": 2, "s": -2, "A": -1}, 1.0),
    "T": ({"kg": 1, "s": -2, "A": -1}, 1.0),
    "H": ({"kg": 1, "m": 2, "s": -2, "A": -2}, 1.0),
    "l": ({"m": 3}, 1e-3), "L": ({"m": 3}, 1e-3),
    "bar": ({"kg": 1, "m": -1, "s": -2}, 1e5),
    "min": ({"s": 1}, 60.0), "h": ({"s": 1}, 3600.0), "d": ({"s": 1}, 86400.0),
    "deg": ({"rad": 1}, math.pi / 180.0),
    "rev": ({"rad": 1}, 2.0 * math.pi),
    "rpm": ({"rad": 1, "s": -1}, 2.0 * math.pi / 60.0),
    "degC": ({"K": 1}, 1.0, 273.15),
}
_NO_PREFIX = {"kg", "min", "h", "d", "deg", "rev", "rpm", "degC", "sr"}
_PREFIXES = {
    "Y": 1e24, "Z": 1e21, "E": 1e18, "P": 1e15, "T": 1e12, "G": 1e9, "M": 1e6, "k": 1e3,
    "h": 1e2, "da": 1e1, "d": 1e-1, "c": 1e-2, "m": 1e-3, "u": 1e-6, "\u00b5": 1e-6,
    "n": 1e-9, "p": 1e-12, "f": 1e-15, "a": 1e-18, "z": 1e-21, "y": 1e-24,
}
_TOKEN = (r"\s*(?:(?P<op>[A-Za-z\u00b5]+)(?P<exp>[+-]?\d+)?|(?P<one>1)(?![0-9])"
          r"|(?P<punct>[./()]))")
_token = None  # _TOKEN compiled, at the first unit parsed (a run whose units agree parses none)


class UnitError(ValueError):
    """A unit string that does not follow the unit grammar or uses an unknown symbol."""


class Unit(namedtuple("Unit", "exponents factor offset", defaults=(1.0, 0.0))):
    """A parsed unit: SI value = factor * value + offset, dimension = base exponents
    (``exponents``: base unit -> non-zero integer exponent). ``collections.namedtuple``,
    not ``typing.NamedTuple``: the same tuple without importing ``typing`` on a run's path."""

    __slots__ = ()

    def same_as(self, other, rel_tol=1e-12):
        """True when both units measure the same quantity on the same scale."""
        return (self.exponents == other.exponents
                and math.isclose(self.factor, other.factor, rel_tol=rel_tol)
                and math.isclose(self.offset, other.offset, rel_tol=rel_tol, abs_tol=1e-12))


def _tokens(text):
    global _token
    if _token is None:
        _token = re.compile(_TOKEN)
    pos, out = 0, []
    while pos < len(text):
        if text[pos:].strip() == "":
            break
        m = _token.match(text, pos)
        if m is None or m.end() == pos:
            raise UnitError(f"unit {text!r}: unexpected {text[pos:].strip()[:1]!r} at "
                            f"position {pos}")
        if m.group("op"):
            out.append(("op", m.group("op"), int(m.group("exp") or 1)))
        elif m.group("one"):
            out.append(("one", "1", 1))
        else:
            out.append((m.group("punct"), m.group("punct"), 0))
        pos = m.end()
    return out


def _operand(text, symbol):
    """(exponents, factor, offset) of one operand, a symbol or a prefixed symbol."""
    if symbol in _SYMBOLS:
        spec = _SYMBOLS[symbol]
        return spec[0], spec[1], (spec[2] if len(spec) > 2 else 0.0)
    for prefix in sorted(_PREFIXES, key=len, reverse=True):
        rest = symbol[len(prefix):]
        if symbol.startswith(prefix) and rest in _SYMBOLS and rest not in _NO_PREFIX:
            exps, factor = _SYMBOLS[rest][:2]
            return exps, _PREFIXES[prefix] * factor, 0.0
    raise UnitError(f"unit {text!r}: unknown symbol {symbol!r}; known: "
                    f"{', '.join(sorted(_SYMBOLS))}, with SI prefixes (k, m, u, ...)")


class _Parser:
    def __init__(self, text):
        self.text = text
        self.toks = _tokens(text)
        self.i = 0

    def peek(self):
        return self.toks[self.i][0] if self.i < len(self.toks) else None

    def take(self, kind):
        if self.peek() != kind:
            found = self.toks[self.i][1] if self.i < len(self.toks) else "the end"
            raise UnitError(f"unit {self.text!r}: expected {kind!r}, found {found!r}")
        self.i += 1
        return self.toks[self.i - 1]

    def expression(self):
        num = self.numerator()
        if self.peek() == "/":
            self.take("/")
            den = self.denominator()
            return _combine(num, den, -1)
        return num

    def numerator(self):
        if self.peek() == "one":
            self.take("one")
            return {}, 1.0, 0.0
        if self.peek() == "(":
            return self.group()
        return self.factors()

    def denominator(self):
        if self.peek() == "(":
            return self.group()
        return self.factor()

    def group(self):
        self.take("(")
        inner = self.expression()
        self.take(")")
        return inner

    def factors(self):
        result = self.factor()
        while self.peek() == ".":
            self.take(".")
            result = _combine(result, self.factor(), 1)
        return result

    def factor(self):
        _, symbol, power = self.take("op")
        exps, factor, offset = _operand(self.text, symbol)
        if offset and power != 1:
            raise UnitError(f"unit {self.text!r}: {symbol} has an offset and cannot carry an "
                            "exponent")
        return {k: v * power for k, v in exps.items()}, factor ** power, offset


def _combine(a, b, sign):
    if a[2] or b[2]:
        raise UnitError("a unit with an offset (degC) cannot be combined with another unit")
    exps = dict(a[0])
    for k, v in b[0].items():
        exps[k] = exps.get(k, 0) + sign * v
    return exps, a[1] * b[1] ** sign, 0.0


def parse_unit(text):
    """The ``Unit`` of ``text`` (a ``UnitError`` when it is not a unit this grammar knows)."""
    if not isinstance(text, str) or not text.strip():
        raise UnitError(f"unit {text!r}: give a unit string such as 'm', 'N.s/m' or '1'")
    parser = _Parser(text.strip())
    exps, factor, offset = parser.expression()
    if parser.i != len(parser.toks):
        raise UnitError(f"unit {text!r}: unexpected {parser.toks[parser.i][1]!r} after a "
                        "complete unit (write products with '.', e.g. 'N.m')")
    return Unit({k: v for k, v in exps.items() if v}, factor, offset)


def base_units(text):
    """SI base-unit exponents of ``text`` ('N.s/m' -> {'kg': 1, 's': -1}), None if unknown."""
    try:
        return parse_unit(text).exponents
    except UnitError:
        return None


def base_unit_attributes(text):
    """The attributes of an FMI 2.0 ``BaseUnit`` / SSP ``ssc:BaseUnit`` for ``text``
    (strings, defaults left out: ``"1"`` -> {}), or None when ``text`` is not a known unit."""
    try:
        unit = parse_unit(text)
    except UnitError:
        return None
    attrs = {k: str(unit.exponents[k]) for k in BASE if k in unit.exponents}
    if unit.factor != 1.0:
        attrs["factor"] = repr(unit.factor)
    if unit.offset != 0.0:
        attrs["offset"] = repr(unit.offset)
    return attrs


def compare_units(a, b):
    """None when units ``a`` and ``b`` agree (same text, or the same base units, factor and
    offset), else a short reason why a value in ``a`` is not a value in ``b``."""
    if a == b:
        return None
    try:
        ua, ub = parse_unit(a), parse_unit(b)
    except UnitError:
        return f"unit {a} differs from {b}"
    if ua.exponents != ub.exponents:
        return f"unit {a} is not the dimension of {b}"
    if not ua.same_as(ub):
        return f"unit {a} is {b} scaled (factor {ua.factor / ub.factor:g}); both ends need one unit"
    return None
