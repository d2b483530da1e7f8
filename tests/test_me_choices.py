"""The Model Exchange path's choices (orchestrator.engine.model_exchange): which
interface a component runs, which solver with which options, each refused with a
message that names the bad input and the choices. Pure Python: fake models."""

from pathlib import Path
from types import SimpleNamespace

import pytest

from orchestrator.engine import model_exchange as me
from orchestrator.engine.errors import ConfigError


def model(cs=True, mx=True, name="m.fmu"):
    md = SimpleNamespace(coSimulation=object() if cs else None,
                         modelExchange=object() if mx else None)
    return SimpleNamespace(md=md, path=Path("/x") / name)


@pytest.mark.parametrize(("text", "name"), [
    ("CS", "CoSimulation"), (" cosimulation ", "CoSimulation"), ("Co-Simulation", "CoSimulation"),
    ("me", "ModelExchange"), ("ModelExchange", "ModelExchange"),
    ("model-exchange", "ModelExchange"), ("any", None), ("", None), ("FMI", None),
])
def test_interface_names(text, name):
    assert me.interface_name(text) == name


def test_interfaces_offered_and_chosen():
    assert me.interfaces_of(model()) == ("CoSimulation", "ModelExchange")
    assert me.interfaces_of(model(cs=False)) == ("ModelExchange",)
    assert me.interfaces_of(model(mx=False)) == ("CoSimulation",)
    assert me.choose_interface(model()) == "CoSimulation"  # preferred when offered
    assert me.choose_interface(model(cs=False)) == "ModelExchange"
    assert me.choose_interface(model(), "me") == "ModelExchange"
    assert me.choose_interface(model(), "cs", component="c") == "CoSimulation"


@pytest.mark.parametrize(("m", "requested", "component", "message"), [
    (model(), "FMI3", "c", "component 'c' (m.fmu): unknown FMI interface 'FMI3'; choose "
     "CoSimulation or ModelExchange"),
    (model(mx=False), "ME", None, "m.fmu: the FMU has no ModelExchange interface; it offers "
     "CoSimulation"),
    (model(cs=False, mx=False), "CS", "c", "component 'c' (m.fmu): the FMU has no CoSimulation "
     "interface; it offers none"),
    (model(cs=False, mx=False), None, "c", "component 'c' (m.fmu): the FMU has neither a "
     "CoSimulation nor a ModelExchange interface"),
])
def test_interface_refusals_name_the_component_and_the_choices(m, requested, component,
                                                                message):
    with pytest.raises(ConfigError) as err:
        me.choose_interface(m, requested, component=component)
    assert str(err.value) == message


def test_requested_interfaces_come_from_the_ssd_then_the_caller():
    system = SimpleNamespace(components={
        "a": SimpleNamespace(implementation="ModelExchange"),
        "b": SimpleNamespace(implementation="any"),
        "c": SimpleNamespace(implementation="CoSimulation")})
    assert me.requested_interfaces(system) == {"a": "ModelExchange", "c": "CoSimulation"}
    assert me.requested_interfaces(system, {"a": "CS", "b": "ME"}) == {
        "a": "CS", "b": "ME", "c": "CoSimulation"}


def test_solver_and_options_are_checked():
    assert me.check_solver("RK4") == ("RK4", {})
    assert me.check_solver("CVode", {"rtol": 1e-8, "max_step": 1}) == (
        "CVode", {"rtol": 1e-8, "max_step": 1})
    with pytest.raises(ConfigError) as err:
        me.check_solver("Euler")
    assert str(err.value) == "unknown Model Exchange solver 'Euler'; choose one of CVode, RK4"
    with pytest.raises(ConfigError) as err:
        me.check_solver("RK4", {"rk4_step": 0.1, "order": 5, "atol": 1})
    assert str(err.value) == ("unknown solver option(s) atol, order; known: rtol, max_step, "
                              "rk4_step")
    for bad in (0, -1.0, float("inf"), float("nan"), "0.1", None):
        with pytest.raises(ConfigError) as err:
            me.check_solver("RK4", {"rk4_step": bad})
        assert str(err.value) == f"solver option rk4_step = {bad!r}: give a finite number > 0"
    assert me.check_solver("RK4", {"rk4_step": 5e-324})[1] == {"rk4_step": 5e-324}
