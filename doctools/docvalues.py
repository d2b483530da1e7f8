"""Parameter values quoted in prose docs, generated from the cores' ``PARAMETERS``.

``docs/thesis-reading.md`` decides each reading and quotes the defaults it relies
on. Every quoted default is written ```name` = VALUE UNIT`` (``name`` a controller
parameter, or ``plant.name`` / a plant-only name), and this module rewrites VALUE
and UNIT from ``PARAMETERS``, so the page cannot drift from the code:

    python -m doctools.docvalues docs/thesis-reading.md          # check
    python -m doctools.docvalues --write docs/thesis-reading.md  # rewrite

``tests/test_docs.py`` runs the check. A parameter name followed by a bare number
in any other form (``name` (10 ...``, ``name` 5 ...``) is refused, because it
would not be kept up to date.
"""

import argparse
import re
import sys

from controller_fmu.core import PARAMETERS as CONTROLLER
from plant_fmu.core import PARAMETERS as PLANT

# `name` = NUMBER [UNIT]; UNIT is the code's unit text (no spaces, not ending a sentence's
# full stop) or absent
_QUOTE = re.compile(r"`(?:(controller|plant)\.)?(\w+)` = (-?[0-9][0-9.e+-]*)"
                    r"((?: [^\s,;)]*[^\s,;.)])?)")
_BARE = re.compile(r"`(?:(?:controller|plant)\.)?(\w+)`\s*(?:\(|late \()?\s*-?[0-9]")


def lookup(component, name):
    """(default, unit) of a quoted parameter; ``component`` may be None (unambiguous names)."""
    tables = {"controller": CONTROLLER, "plant": PLANT}
    if component:
        table = tables[component]
        if name not in table:
            raise KeyError(f"{component}.{name} is not a parameter")
        return table[name][0], table[name][1]
    where = [c for c, table in tables.items() if name in table]
    if len(where) != 1:
        raise KeyError(f"`{name}` is {'ambiguous' if where else 'not a parameter'}; "
                       "write `controller.NAME` or `plant.NAME`")
    entry = tables[where[0]][name]
    return entry[0], entry[1]


def format_value(value):
    return repr(value) if isinstance(value, bool) else f"{value:g}"


def sync(text):
    """``text`` with every quoted default rewritten from the code; raises ValueError."""
    problems = []

    def replace(match):
        component, name = match.group(1), match.group(2)
        try:
            default, unit = lookup(component, name)
        except KeyError as exc:
            problems.append(str(exc.args[0]))
            return match.group(0)
        prefix = f"{component}." if component else ""
        return f"`{prefix}{name}` = {format_value(default)}" + (f" {unit}" if unit else "")

    out = _QUOTE.sub(replace, text)
    for match in _BARE.finditer(text):
        if match.group(1) in CONTROLLER or match.group(1) in PLANT:
            problems.append(f"{match.group(0)!r}: quote a default as `name` = VALUE UNIT")
    if problems:
        raise ValueError("; ".join(problems))
    return out


def quoted(text):
    """[(component or None, name, value text)] of every quoted default in ``text``."""
    return [(m.group(1), m.group(2), m.group(3)) for m in _QUOTE.finditer(text)]


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m doctools.docvalues")
    parser.add_argument("paths", nargs="+")
    parser.add_argument("--write", action="store_true", help="rewrite the files in place")
    args = parser.parse_args(argv)
    stale = []
    for path in args.paths:
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
        new = sync(text)
        if new != text:
            if args.write:
                with open(path, "w", encoding="utf-8") as fh:
                    fh.write(new)
                print(f"{path}: rewritten")
            else:
                stale.append(path)
    for path in stale:
        print(f"{path}: quotes defaults the code no longer has; rerun with --write")
    return 1 if stale else 0


if __name__ == "__main__":
    sys.exit(main())
