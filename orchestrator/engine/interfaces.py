"""The FMI interface of a component (CoSimulation or ModelExchange) and the Model Exchange
solvers by name: what the pre-flight check, the master and the command line decide before
any Model Exchange FMU is stepped. The stepping itself is ``model_exchange.MEInstance``'s,
imported only for a run that has such a component (which also takes numpy and fmpy's
solver)."""

import math

from .errors import ConfigError
from .ssp import CO_SIMULATION, MODEL_EXCHANGE

SOLVERS = ("CVode", "RK4")
DEFAULT_SOLVER = SOLVERS[0]
SOLVER_OPTIONS = {"rtol": "CVode", "max_step": "CVode", "rk4_step": "RK4"}  # whose option
INTERFACES = (CO_SIMULATION, MODEL_EXCHANGE)

# what a user may write for an interface, case-insensitive
ALIASES = {"cs": CO_SIMULATION, "cosimulation": CO_SIMULATION, "co-simulation": CO_SIMULATION,
           "me": MODEL_EXCHANGE, "modelexchange": MODEL_EXCHANGE,
           "model-exchange": MODEL_EXCHANGE}


def interface_name(text):
    """The FMI interface ``text`` names (CS, ME, CoSimulation, ModelExchange), else None."""
    return ALIASES.get(str(text).strip().lower())


def requested_interfaces(system, interfaces=None):
    """The interfaces asked for, by component: each SSD component's ``implementation``
    when it names one (SSP 1.0; "any" leaves the choice to the master), then
    ``interfaces`` (the caller's) on top."""
    out = {name: c.implementation for name, c in system.components.items()
           if c.implementation != "any"}
    out.update(interfaces or {})
    return out


def interfaces_of(model):
    """The FMI interfaces an ``FMUModel`` offers, CoSimulation first."""
    md = model.md
    return tuple(name for name, elem in ((CO_SIMULATION, md.coSimulation),
                                         (MODEL_EXCHANGE, md.modelExchange)) if elem is not None)


def choose_interface(model, requested=None, component=None):
    """The interface the master uses for ``model``: ``requested`` (a ``ConfigError``
    when the FMU lacks it), else CoSimulation when offered, else ModelExchange."""
    offered = interfaces_of(model)

    def who():  # for an error only: the model's path is a pathlib.Path
        return f"component {component!r} ({model.path.name})" if component else model.path.name

    if requested is not None:
        name = interface_name(requested)
        if name is None:
            raise ConfigError(f"{who()}: unknown FMI interface {requested!r}; choose "
                              f"{CO_SIMULATION} or {MODEL_EXCHANGE}")
        if name not in offered:
            raise ConfigError(f"{who()}: the FMU has no {name} interface; it offers "
                              f"{', '.join(offered) or 'none'}")
        return name
    if not offered:
        raise ConfigError(f"{who()}: the FMU has neither a CoSimulation nor a ModelExchange "
                          "interface")
    return offered[0]


def check_solver(solver, options=None):
    if solver not in SOLVERS:
        raise ConfigError(f"unknown Model Exchange solver {solver!r}; choose one of "
                          f"{', '.join(SOLVERS)}")
    options = dict(options or {})
    unknown = set(options) - set(SOLVER_OPTIONS)
    if unknown:
        raise ConfigError(f"unknown solver option(s) {', '.join(sorted(unknown))}; known: "
                          f"{', '.join(SOLVER_OPTIONS)}")
    for key, value in options.items():
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ConfigError(f"solver option {key} = {value!r}: give a finite number > 0")
    return solver, options
