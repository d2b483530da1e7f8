"""Scenario sources read and checked, without the ``Scenario`` class (``scenario.py``).

A source is a shipped name, a path to a TOML file, TOML text, or the waypoints alone
inline as a JSON list (``scenario.py`` describes them). ``scenario_table`` reads one into
its table; ``scenario_fields`` checks a table. ``read_scenario`` does both, for a caller
that needs only the checked fields (the orchestrator, before it instantiates an FMU) and
so imports no ``dataclasses``; ``scenario.load_scenario`` builds the ``Scenario`` from the
same two.
"""

import json
import math
import os

from .errors import ScenarioError

SCENARIO_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "scenarios")
MAX_DURATION = 86400.0  # s; one day bounds a run's memory and time
MAX_ABS_POSITION = 1000.0  # m
MAX_WAYPOINTS = 10000
MIN_SEGMENT = 1e-3  # s between waypoints; shorter moves are no motion a human makes
_KEYS = {"name", "description", "duration", "waypoints"}


def shipped_scenarios(directory=None):
    """Names of the scenarios shipped in ``directory`` (default ``SCENARIO_DIR``)."""
    directory = SCENARIO_DIR if directory is None else directory
    return sorted(f[:-5] for f in os.listdir(directory) if f.endswith(".toml"))


def _number(value, what, where):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"scenario {where}: {what} must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ScenarioError(f"scenario {where}: {what} must be finite, got {value!r}")
    return value


def scenario_fields(data, where, parse_waypoints):
    """(name, description, waypoints, duration) of a scenario table, validated: the keys,
    the name, the waypoints (``parse_waypoints``), and a duration in (0, MAX_DURATION] that
    does not end before the last waypoint (default: the last waypoint's time)."""
    if not isinstance(data, dict):
        raise ScenarioError(f"scenario {where}: expected a table, got {type(data).__name__}")
    unknown = sorted(set(data) - _KEYS)
    if unknown:
        raise ScenarioError(
            f"scenario {where}: unknown key(s) {', '.join(map(repr, unknown))}; "
            f"allowed: {', '.join(sorted(_KEYS))}")
    name = data.get("name")
    if not isinstance(name, str) or not name.strip():
        raise ScenarioError(
            f"scenario {where}: 'name' must be a non-empty string, got {name!r}")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ScenarioError(f"scenario {where}: 'description' must be a string")
    points = parse_waypoints(data.get("waypoints"), f"{where} ({name})")
    if "duration" in data:
        duration = _number(data["duration"], "'duration'", where)
    else:
        duration = points[-1][0]
    if not 0.0 < duration <= MAX_DURATION:
        raise ScenarioError(
            f"scenario {where}: duration must be in (0, {MAX_DURATION:g}] s, got {duration!r}; "
            "set 'duration' or give a last waypoint at a later time")
    last = points[-1][0]
    if duration < last:
        raise ScenarioError(
            f"scenario {where}: duration {duration:g} s ends before the last waypoint at "
            f"t = {last:g} s, which the task would never reach; set duration >= {last:g} "
            "or drop the waypoints after it")
    return name, description, points, duration


def check_waypoint_time(n, t, points, where):
    """Waypoint ``n``'s time ``t`` after the waypoints ``points`` (tuples, time first): the
    first at t >= 0, each later one at least ``MIN_SEGMENT`` after the one before."""
    if n == 0 and t < 0.0:
        raise ScenarioError(f"scenario {where}: waypoint 0 time must be >= 0, got {t}")
    if points and not t - points[-1][0] >= MIN_SEGMENT:
        raise ScenarioError(
            f"scenario {where}: waypoint times must increase strictly, by at least "
            f"{MIN_SEGMENT:g} s; waypoint {n} has t = {t} after t = {points[-1][0]}; "
            "sort the waypoints or fix the times")


def _parse_waypoints(raw, where):
    if not isinstance(raw, (list, tuple)) or len(raw) == 0:
        raise ScenarioError(
            f"scenario {where}: 'waypoints' must be a non-empty list of [t, x] pairs, got {raw!r}")
    if len(raw) > MAX_WAYPOINTS:
        raise ScenarioError(f"scenario {where}: more than {MAX_WAYPOINTS} waypoints")
    points = []
    for n, item in enumerate(raw):
        if not isinstance(item, (list, tuple)) or len(item) != 2:
            raise ScenarioError(
                f"scenario {where}: waypoint {n} must be a pair [t, x], got {item!r}")
        t = _number(item[0], f"waypoint {n} time", where)
        x = _number(item[1], f"waypoint {n} position", where)
        if abs(x) > MAX_ABS_POSITION:
            raise ScenarioError(
                f"scenario {where}: waypoint {n} position {x} m is beyond +-{MAX_ABS_POSITION:g} m")
        check_waypoint_time(n, t, points, where)
        points.append((t, x))
    return tuple(points)


def scenario_table(spec, directory=None, toml_loads=None):
    """(table, where) of a scenario name, file path, TOML text or inline JSON waypoints:
    the table as read, not yet checked (``scenario_fields``), and where it came from.

    A name is a scenario shipped in ``directory`` (default ``SCENARIO_DIR``).
    ``toml_loads``: what parses TOML text into a table, raising ``ValueError`` on bad
    TOML as ``tomllib.loads`` does (the default; a caller may keep parsed tables).
    """
    if not isinstance(spec, str) or not spec.strip():
        raise ScenarioError(f"scenario must be a name, a path or inline waypoints, got {spec!r}")
    text = spec.strip()
    if text.startswith("["):
        return {"name": "inline", "waypoints": inline_waypoints(text)}, "<inline>"
    # TOML text always has a key = value; an existing file is a path whatever its name
    if "=" in text and ("\n" in text or text.startswith("name")) and not os.path.isfile(text):
        return _toml_table(text, "<inline TOML>", toml_loads)
    directory = SCENARIO_DIR if directory is None else directory
    shipped = shipped_scenarios(directory)
    if text in shipped:
        path = os.path.join(directory, text + ".toml")
    elif os.path.isfile(text):
        path = text
    elif os.path.isdir(text):
        raise ScenarioError(
            f"scenario {text!r} is a directory; give a scenario file (a .toml in it, e.g. "
            f"{os.path.join(text, 'my_scenario.toml')}) or a shipped name "
            f"({', '.join(shipped)})")
    else:
        shown = text if len(text) <= 80 else text[:77] + "..."
        import difflib  # only for a name that is not shipped

        close = difflib.get_close_matches(text, list(shipped), n=2, cutoff=0.6)
        hint = f"; did you mean {' or '.join(map(repr, close))}?" if close else ""
        raise ScenarioError(
            f"unknown scenario {shown!r}: not a shipped scenario ({', '.join(shipped)}) "
            f"and no such file{hint}")
    return _toml_table(scenario_file_text(path), path, toml_loads)


def _toml_table(text, where, toml_loads=None):
    if toml_loads is None:
        import tomllib  # with typing and datetime: only when TOML is parsed

        toml_loads = tomllib.loads
    try:
        data = toml_loads(text)
    except RecursionError:
        raise ScenarioError(f"scenario {where} is nested too deeply to be a scenario") from None
    except ValueError as exc:  # tomllib.TOMLDecodeError
        raise ScenarioError(f"scenario {where} is not valid TOML: {exc}") from None
    return data, where


MAX_SCENARIO_FILE_BYTES = 1_000_000


def scenario_file_text(path):
    """The text of the scenario file ``path``: at most ``MAX_SCENARIO_FILE_BYTES``, UTF-8."""
    try:
        with open(path, "rb") as fh:
            raw = fh.read(MAX_SCENARIO_FILE_BYTES + 1)
    except OSError as exc:
        raise ScenarioError(f"cannot read scenario file {path!r}: {exc}") from None
    if len(raw) > MAX_SCENARIO_FILE_BYTES:
        raise ScenarioError(f"scenario file {path!r} is larger than 1 MB")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ScenarioError(f"scenario file {path!r} is not UTF-8 text") from None


def inline_waypoints(text):
    """The waypoints of an inline scenario, ``text`` a JSON list (``[[t, x], ...]``)."""
    try:
        return json.loads(text)
    except ValueError as exc:
        raise ScenarioError(f"inline scenario waypoints are not valid JSON: {exc}") from None
    except RecursionError:
        raise ScenarioError("inline scenario waypoints are nested too deeply") from None


def read_scenario(spec, directory=None, toml_loads=None):
    """(name, description, waypoints, duration) of a scenario source, checked as
    ``load_scenario`` checks it (``scenario_table``, then ``scenario_fields``); raises
    ScenarioError."""
    return scenario_fields(*scenario_table(spec, directory, toml_loads), _parse_waypoints)


def scenario_toml(name, description, waypoints, duration):
    """A scenario's fields as TOML text (``Scenario.to_toml``)."""
    lines = [f"name = {json.dumps(name)}"]
    if description:
        lines.append(f"description = {json.dumps(description)}")
    lines.append(f"duration = {duration!r}")
    pts = ", ".join(f"[{t!r}, {x!r}]" for t, x in waypoints)
    lines.append(f"waypoints = [{pts}]")
    return "\n".join(lines) + "\n"
