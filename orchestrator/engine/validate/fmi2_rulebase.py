"""What an FMI 2.0 static rule is, and the helpers the rules share.

A ``Rule`` has an id (``fmi2-...``), the section of the FMI 2.0 standard it comes
from, a title, a one-line fix and a function ``check(model) -> [Finding]``; each rule
module lists its rules in a table ``RULES`` at its end, in the order they run. A
``Finding`` names the variable or element it is about and says what is wrong.
The 2.2.7 causality x variability x initial table lives here because several
rules (initial, start, InitialUnknowns, dependencies) need a variable's
effective ``initial``.
"""

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Rule:
    id: str
    section: str
    title: str
    fix: str
    check: object  # callable(Model) -> list[Finding]


@dataclass(frozen=True)
class Finding:
    rule: str      # rule id
    subject: str   # the variable, element or file it is about
    message: str
    warning: bool = False  # said, but does not fail the check


# -- the table of 2.2.7 -------------------------------------------------------------
#
# Cells of causality x variability. A: initial = exact only; B: approx or calculated
# (default calculated); C: exact, approx or calculated (default calculated); D (input)
# and E (independent): no initial attribute. Every other cell is not allowed, with the
# reason the standard gives for it.

CAUSALITIES = ("parameter", "calculatedParameter", "input", "output", "local", "independent")
VARIABILITIES = ("constant", "fixed", "tunable", "discrete", "continuous")

CELLS = {
    ("parameter", "fixed"): "A", ("parameter", "tunable"): "A",
    ("calculatedParameter", "fixed"): "B", ("calculatedParameter", "tunable"): "B",
    ("input", "discrete"): "D", ("input", "continuous"): "D",
    ("output", "constant"): "A", ("output", "discrete"): "C", ("output", "continuous"): "C",
    ("local", "constant"): "A", ("local", "fixed"): "B", ("local", "tunable"): "B",
    ("local", "discrete"): "C", ("local", "continuous"): "C",
    ("independent", "continuous"): "E",
}
INITIAL_ALLOWED = {"A": ("exact",), "B": ("approx", "calculated"),
                   "C": ("exact", "approx", "calculated"), "D": (), "E": ()}
INITIAL_DEFAULT = {"A": "exact", "B": "calculated", "C": "calculated", "D": None, "E": None}


def invalid_cell_reason(causality, variability):
    """Why a causality x variability cell of 2.2.7 is not allowed (for a message)."""
    if causality in ("parameter", "calculatedParameter"):
        return "parameters are fixed or tunable by definition"
    if causality == "input":
        return ("an input must be able to change during the simulation (a fixed or "
                "tunable value is a parameter)")
    if causality == "output":
        return "a fixed or tunable output is a calculatedParameter"
    if causality == "independent":
        return "the independent variable (time) is continuous"
    return "not a cell of the table"


def cell(var):
    """The table cell (A-E) of a variable, or None when its combination is not allowed."""
    return CELLS.get((var.causality, var.variability))


def effective_initial(var):
    """``initial`` as written, else its default from the table; None for inputs, the
    independent variable and combinations the table does not allow."""
    c = cell(var)
    if c is None or c in ("D", "E"):
        return None
    return var.initial if var.initial is not None else INITIAL_DEFAULT[c]


# -- values ------------------------------------------------------------------------

def parse_number(text, type_name):
    """A Real/Integer/Enumeration attribute value as a number, or None if it does not
    parse (xs:double accepts INF, -INF and NaN)."""
    if text is None:
        return None
    try:
        return int(text.strip()) if type_name in ("Integer", "Enumeration") else float(text)
    except ValueError:
        return None


def effective_attr(model, var, name):
    """A type attribute (unit, min, max, nominal, displayUnit ...) of a variable: its
    own, else the one of its declaredType (2.2.3: the variable's attributes override)."""
    if name in var.type_attrs:
        return var.type_attrs[name]
    declared = model.types.get(var.declared_type) if var.declared_type else None
    if declared is not None and declared[0] == var.type:
        return declared[1].get(name)
    return None


def is_finite(x):
    return x is not None and math.isfinite(x)
