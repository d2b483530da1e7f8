"""``phri-cosim list scenarios|controllers|parameters``: what the study ships, from its tables;
scenarios and controllers of every study kind (``StudyKind.listing``: the planar scenarios
and strategies), with the kind's name in the ``study`` column."""

from controller_fmu.core.params import PARAMETERS as CONTROLLER_PARAMETERS
from plant_fmu.core.params import PARAMETERS as PLANT_PARAMETERS
from plant_fmu.core.scenario import load_scenario, shipped_scenarios

from . import kinds
from .controllers import CONTROLLERS
from .record import PER_RUN

TOPICS = ("scenarios", "controllers", "parameters")
RULES = {"pos": "> 0", "nonneg": ">= 0", "real": "any finite", "bool": "true/false",
         "period": "[1e-4, 1] s", "delay": "[0, 1] s", "seed": "[0, 2^31-1]",
         "scenario": "name, file or waypoints"}
TABLES = (("plant", PLANT_PARAMETERS), ("controller", CONTROLLER_PARAMETERS))


def rows(topic):
    """The table of ``topic`` as a list of tuples, the header first."""
    if topic == "scenarios":
        out = [("name", "study", "duration (s)", "waypoints", "description")]
        for name in shipped_scenarios():
            s = load_scenario(name)
            out.append((name, kinds.DEFAULT, f"{s.duration:g}", str(len(s.waypoints)),
                        s.description or ""))
        return out + _other_kinds(topic)
    if topic == "controllers":
        return [("name", "study", "variable_impedance", "internal_force_control")] + [
            (name, kinds.DEFAULT, str(sw["variable_impedance"]).lower(),
             str(sw["internal_force_control"]).lower())
            for name, sw in CONTROLLERS.items()] + _other_kinds(topic)
    if topic == "parameters":
        out = [("parameter", "default", "unit", "range", "description")]
        for component, table in TABLES:
            for name, (default, unit, rule, description) in table.items():
                address = f"{component}.{name}"
                note = " (set by the run)" if address in PER_RUN else ""
                out.append((address, repr(default) if isinstance(default, str) else
                            str(default).lower() if isinstance(default, bool) else f"{default:g}",
                            unit, RULES.get(rule, rule), description + note))
        return out
    raise ValueError(topic)


def _other_kinds(topic):
    """The rows of ``topic`` the other study kinds list, each tagged with its kind."""
    return [(row[0], name, *row[1:]) for name in kinds.names() if name != kinds.DEFAULT
            for row in (kinds.get(name).listing or (lambda topic: []))(topic)]
