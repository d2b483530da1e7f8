"""Planar scenarios: pose waypoints [t, x, y, theta], minimum jerk per coordinate.

A planar scenario is ``name``, optional ``description``, optional ``duration`` and
``waypoints = [[t, x, y, theta], ...]`` (s, m, m, rad). Each coordinate follows its
own minimum-jerk segments between consecutive waypoints (the 1D scenario's
polynomial, ``plant_fmu.core.scenario``): the reference is three 1D scenarios on
the same times. A 1D scenario (``[[t, x], ...]``: a shipped name such as
``scenario1``, a file or inline JSON) is the axial case, y = theta = 0.

Sources: a shipped planar name (``shipped_planar_scenarios()``), a shipped 1D name,
``random:SEED`` (a seeded random task, ``generate``), a path to a TOML file, TOML text,
or inline JSON.
"""

import os
import tomllib
from dataclasses import dataclass

from ..errors import ScenarioError
from ..scenario import Scenario, load_scenario
from ..scenario_text import (
    MAX_ABS_POSITION,
    MAX_WAYPOINTS,
    _number,
    check_waypoint_time,
    inline_waypoints,
    scenario_fields,
    scenario_file_text,
    shipped_scenarios,
)
from .generate import MAX_SEED, PREFIX, random_scenario_data

PLANAR_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "scenarios")
MAX_ABS_ANGLE = 100.0  # rad; about 16 turns


def shipped_planar_scenarios(directory=None):
    """Names of the planar scenarios shipped in ``directory`` (default ``PLANAR_DIR``)."""
    directory = PLANAR_DIR if directory is None else directory
    return sorted(f[:-5] for f in os.listdir(directory) if f.endswith(".toml"))


def scenario_dirs(core_dir=None):
    """(planar, 1D) folders of shipped scenarios in the core package at ``core_dir`` (an
    FMU instance's own copy, so it never reads another extraction's files); the
    package's own folders for None."""
    if core_dir is None:
        return PLANAR_DIR, None
    return os.path.join(core_dir, "planar", "scenarios"), os.path.join(core_dir, "scenarios")


@dataclass(frozen=True)
class PlanarScenario:
    """A validated planar scenario; ``reference(t)`` gives the pose and its derivatives."""

    name: str
    waypoints: tuple  # ((t, x, y, theta), ...)
    duration: float
    description: str = ""

    def __post_init__(self):
        axes = []
        for i in (1, 2, 3):
            axes.append(Scenario(name=self.name, duration=self.duration,
                                 waypoints=tuple((w[0], w[i]) for w in self.waypoints)))
        object.__setattr__(self, "axes", tuple(axes))

    @property
    def axial(self):
        """True when y and theta are zero throughout (the 1D case)."""
        return all(w[2] == 0.0 and w[3] == 0.0 for w in self.waypoints)

    def reference(self, t):
        """((x, y, theta), (vx, vy, omega), (ax, ay, alpha)) of the reference at t."""
        (x, vx, ax), (y, vy, ay), (th, om, al) = (a.reference(t) for a in self.axes)
        return (x, y, th), (vx, vy, om), (ax, ay, al)

    @classmethod
    def from_dict(cls, data, where="<dict>"):
        name, description, points, duration = scenario_fields(data, where, _parse_waypoints)
        return cls(name=name, waypoints=points, duration=duration, description=description)

    @classmethod
    def from_1d(cls, scenario):
        """The axial planar scenario of a 1D one: y = theta = 0."""
        return cls(name=scenario.name, duration=scenario.duration,
                   description=scenario.description,
                   waypoints=tuple((t, x, 0.0, 0.0) for t, x in scenario.waypoints))


def _parse_waypoints(raw, where):
    if not isinstance(raw, (list, tuple)) or len(raw) == 0:
        raise ScenarioError(f"scenario {where}: 'waypoints' must be a non-empty list of "
                            f"[t, x, y, theta] (or [t, x]) entries, got {raw!r}")
    if len(raw) > MAX_WAYPOINTS:
        raise ScenarioError(f"scenario {where}: more than {MAX_WAYPOINTS} waypoints")
    width = len(raw[0]) if isinstance(raw[0], (list, tuple)) else None
    if width not in (2, 4):
        raise ScenarioError(f"scenario {where}: waypoint 0 must be [t, x, y, theta] "
                            f"(or [t, x] for a carry along the axis), got {raw[0]!r}")
    points = []
    for n, item in enumerate(raw):
        if not isinstance(item, (list, tuple)) or len(item) != width:
            raise ScenarioError(
                f"scenario {where}: waypoint {n} must have {width} numbers like waypoint 0 "
                f"([t, x, y, theta] or [t, x] throughout), got {item!r}")
        t = _number(item[0], f"waypoint {n} time", where)
        values = [_number(v, f"waypoint {n} {what}", where)
                  for v, what in zip(item[1:], ("x", "y", "theta"), strict=False)]
        while len(values) < 3:
            values.append(0.0)
        x, y, theta = values
        if max(abs(x), abs(y)) > MAX_ABS_POSITION:
            raise ScenarioError(f"scenario {where}: waypoint {n} position ({x}, {y}) m is "
                                f"beyond +-{MAX_ABS_POSITION:g} m")
        if abs(theta) > MAX_ABS_ANGLE:
            raise ScenarioError(f"scenario {where}: waypoint {n} heading {theta} rad is beyond "
                                f"+-{MAX_ABS_ANGLE:g} rad; give theta in radians")
        check_waypoint_time(n, t, points, where)
        points.append((t, x, y, theta))
    return tuple(points)


def _random(text):
    raw = text[len(PREFIX):]
    if not raw.isdigit() or int(raw) > MAX_SEED:
        raise ScenarioError(f"random scenario {text!r}: give random:SEED with SEED an integer "
                            f"in [0, {MAX_SEED}], e.g. random:7")
    return PlanarScenario.from_dict(random_scenario_data(int(raw)), text)


def _from_toml_text(text, where):
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"scenario {where} is not valid TOML: {exc}") from None
    except RecursionError:
        raise ScenarioError(f"scenario {where} is nested too deeply to be a scenario") from None
    return PlanarScenario.from_dict(data, where)


def load_planar_scenario(spec, core_dir=None):
    """Resolve a planar or 1D scenario: name, file path, TOML text or inline JSON; shipped
    names are looked up in the core package at ``core_dir`` (``scenario_dirs``)."""
    if isinstance(spec, PlanarScenario):
        return spec
    if isinstance(spec, Scenario):
        return PlanarScenario.from_1d(spec)
    if not isinstance(spec, str) or not spec.strip():
        raise ScenarioError(f"scenario must be a name, a path or inline waypoints, got {spec!r}")
    text = spec.strip()
    if text.startswith("["):
        return PlanarScenario.from_dict({"name": "inline", "waypoints": inline_waypoints(text)},
                                        "<inline>")
    if text.startswith(PREFIX):
        return _random(text)
    planar_dir, dir_1d = scenario_dirs(core_dir)
    if text in shipped_planar_scenarios(planar_dir):
        with open(os.path.join(planar_dir, text + ".toml"), encoding="utf-8") as fh:
            return _from_toml_text(fh.read(), text)
    if text in shipped_scenarios(dir_1d):
        return PlanarScenario.from_1d(load_scenario(text, dir_1d))
    if "=" in text and ("\n" in text or text.startswith("name")) and not os.path.isfile(text):
        return _from_toml_text(text, "<inline TOML>")
    if not os.path.isfile(text):
        shown = text if len(text) <= 80 else text[:77] + "..."
        raise ScenarioError(
            f"unknown scenario {shown!r}: not a shipped planar scenario "
            f"({', '.join(shipped_planar_scenarios(planar_dir))}), not a 1D one "
            f"({', '.join(shipped_scenarios(dir_1d))}) and no such file")
    return _from_toml_text(scenario_file_text(text), text)
