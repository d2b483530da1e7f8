"""``phri-cosim list scenarios|controllers|parameters``: what the study ships, from its tables
(the 1D study's and the planar study's: planar scenarios, planar strategies)."""

from controller_fmu.core.params import PARAMETERS as CONTROLLER_PARAMETERS
from controller_fmu.core.planar.params import STRATEGIES
from plant_fmu.core.params import PARAMETERS as PLANT_PARAMETERS
from plant_fmu.core.planar.scenario import load_planar_scenario, shipped_planar_scenarios
from plant_fmu.core.scenario import load_scenario, shipped_scenarios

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
            out.append((name, "1D", f"{s.duration:g}", str(len(s.waypoints)),
                        s.description or ""))
        for name in shipped_planar_scenarios():  # --study planar --scenario NAME
            s = load_planar_scenario(name)
            out.append((name, "planar", f"{s.duration:g}", str(len(s.waypoints)),
                        s.description or ""))
        return out
    if topic == "controllers":
        return [("name", "study", "variable_impedance", "internal_force_control")] + [
            (name, "1D", str(sw["variable_impedance"]).lower(),
             str(sw["internal_force_control"]).lower())
            for name, sw in CONTROLLERS.items()] + [
            (name, "planar", "(strategy)", "") for name in STRATEGIES]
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
