"""Scenarios: waypoints joined by minimum-jerk segments (Flash and Hogan, 1985).

A scenario is ``name``, optional ``description``, optional ``duration`` (s, not before
the last waypoint, default its time) and ``waypoints = [[t, x], ...]`` (s, m). Between
consecutive waypoints the reference is the minimum-jerk polynomial

    x(tau) = x0 + (x1 - x0) (10 tau^3 - 15 tau^4 + 6 tau^5),  tau = (t - t0)/(t1 - t0),

which starts and ends at rest with zero acceleration; before the first waypoint
and after the last the reference holds still.

Sources, wherever a scenario is asked for: a shipped name (``scenario1``,
``scenario2``), a path to a TOML file, TOML text, or the waypoints alone inline as
a JSON list ``[[0, 0], [4, 1.5]]`` (what the FMU's String parameter takes).

Shipped names are looked up in ``directory`` (default ``SCENARIO_DIR``, next to
this file). Inside the FMU the slave passes the ``scenarios`` folder of the
instance's own resources, so an instance never reads another extraction's files.
"""

import bisect
from dataclasses import dataclass

from .errors import ScenarioError  # noqa: F401  (imported from here by callers)
from .scenario_text import (  # noqa: F401  (the limits and the sources: also this module's API)
    MAX_ABS_POSITION,
    MAX_DURATION,
    MAX_WAYPOINTS,
    MIN_SEGMENT,
    SCENARIO_DIR,
    _parse_waypoints,
    scenario_fields,
    scenario_table,
    scenario_toml,
    shipped_scenarios,
)


@dataclass(frozen=True)
class Scenario:
    """A validated scenario; ``reference(t)`` gives (x_des, v_des, a_des)."""

    name: str
    waypoints: tuple
    duration: float
    description: str = ""

    @classmethod
    def from_dict(cls, data, where="<dict>"):
        name, description, points, duration = scenario_fields(data, where, _parse_waypoints)
        return cls(name=name, waypoints=points, duration=duration, description=description)

    def __post_init__(self):
        object.__setattr__(self, "_times", tuple(t for t, _ in self.waypoints))

    def reference(self, t):
        """Minimum-jerk reference (x, v, a) at time t."""
        times = self._times
        i = bisect.bisect_right(times, t)
        if i == 0:
            return self.waypoints[0][1], 0.0, 0.0
        if i == len(times):
            return self.waypoints[-1][1], 0.0, 0.0
        t0, x0 = self.waypoints[i - 1]
        t1, x1 = self.waypoints[i]
        T = t1 - t0
        s = (t - t0) / T
        d = x1 - x0
        s2 = s * s
        s3 = s2 * s
        x = x0 + d * (10.0 * s3 - 15.0 * s3 * s + 6.0 * s3 * s2)
        v = d / T * (30.0 * s2 - 60.0 * s3 + 30.0 * s3 * s)
        a = d / (T * T) * (60.0 * s - 180.0 * s2 + 120.0 * s3)
        return x, v, a

    def to_toml(self):
        return scenario_toml(self.name, self.description, self.waypoints, self.duration)


def load_scenario(spec, directory=None, toml_loads=None):
    """Resolve a scenario name, file path, TOML text or inline JSON waypoints.

    A name is a scenario shipped in ``directory`` (default ``SCENARIO_DIR``).
    ``toml_loads``: what parses TOML text into a table, raising ``ValueError`` on bad
    TOML as ``tomllib.loads`` does (the default; a caller may keep parsed tables).
    """
    if isinstance(spec, Scenario):
        return spec
    return Scenario.from_dict(*scenario_table(spec, directory, toml_loads))
