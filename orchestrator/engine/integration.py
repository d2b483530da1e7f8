"""How a run integrates its components: the FMI interface per component and the solver of
the Model Exchange ones, as one value (``Integration``) for ``simulate``, the study's
``run``/``configure`` and the CLI (``--interface``, ``--solver``, ``--solver-option``).

``None`` in place of an ``Integration`` is the master's default: every component through
CoSimulation when its FMU has it, else ModelExchange, integrated by CVode with its default
options (``orchestrator.engine.model_exchange``).
"""

import math

from .errors import ConfigError
from .interfaces import (
    DEFAULT_SOLVER,
    SOLVER_OPTIONS,
    SOLVERS,
    check_solver,
    interface_name,
)
from .records import field, record

OPTIONS = tuple(SOLVER_OPTIONS)


@record(frozen=True)
class Integration:
    """The FMI interface of some components and the Model Exchange solver of a run.

    ``interfaces``: ``{component: "CoSimulation" | "ModelExchange"}`` (also "CS"/"ME");
    a component not named is run through CoSimulation when its FMU has it, else
    ModelExchange. ``solver``: ``"CVode"`` or ``"RK4"``; ``options`` (numbers > 0):
    ``rtol`` and ``max_step`` of CVode, ``rk4_step`` of RK4. Checked on construction.
    """

    interfaces: dict = field(default_factory=dict)
    solver: str = DEFAULT_SOLVER
    options: dict = field(default_factory=dict)

    def __post_init__(self):
        interfaces = {}
        for component, requested in dict(self.interfaces or {}).items():
            name = interface_name(requested)
            if name is None:
                tail = (f"unknown FMI interface {requested!r}; choose CS (CoSimulation) or "
                        "ME (ModelExchange)")
                raise ConfigError(f"interfaces={{{component!r}: {requested!r}}}: {tail}",
                                  cli_message=f"--interface {component}={requested}: {tail}")
            interfaces[str(component)] = name
        bools = [k for k, v in dict(self.options or {}).items() if isinstance(v, bool)]
        if bools:
            raise ConfigError(f"solver option {bools[0]} = {self.options[bools[0]]!r}: give a "
                              "finite number > 0")
        solver, options = check_solver(self.solver, self.options)
        foreign = [k for k in sorted(options) if SOLVER_OPTIONS[k] != solver]
        if foreign:
            key = foreign[0]
            raise ConfigError(f"solver option {key} is one of {SOLVER_OPTIONS[key]}'s, the solver "
                              f"is {solver}: drop {key} or choose solver={SOLVER_OPTIONS[key]!r}",
                              cli_message=f"--solver-option {key} is one of "
                              f"{SOLVER_OPTIONS[key]}'s, the solver is {solver}: drop it or give "
                              f"--solver {SOLVER_OPTIONS[key]}")
        object.__setattr__(self, "interfaces", interfaces)
        object.__setattr__(self, "solver", solver)
        object.__setattr__(self, "options", {k: float(v) for k, v in sorted(options.items())})

    @property
    def is_default(self):
        """Whether this is what ``None`` means (nothing asked for)."""
        return not self.interfaces and self.solver == DEFAULT_SOLVER and not self.options

    def check_components(self, components):
        """A ConfigError when ``interfaces`` names a component the system does not have."""
        unknown = [c for c in self.interfaces if c not in components]
        if unknown:
            names = ", ".join(components)
            tail = f"the system has no component {unknown[0]!r}; components: {names}"
            raise ConfigError(f"interfaces={{{unknown[0]!r}: ...}}: {tail}",
                              cli_message=f"--interface {unknown[0]}=...: {tail}")

    def preflight_kwargs(self):
        return {"interfaces": dict(self.interfaces), "solver": self.solver}

    def master_kwargs(self):
        return {"interfaces": dict(self.interfaces), "solver": self.solver,
                "solver_options": dict(self.options)}

    def as_config(self, used=None):
        """What run.json's config records: ``used`` (component -> interface, from the
        pre-flight check) else the interfaces asked for, the solver and its options."""
        return {"interfaces": dict(used if used is not None else self.interfaces),
                "solver": self.solver, "solver_options": dict(self.options)}

    def identity(self):
        """Plain data for a run's identity (``orchestrator.study.record``); None for the
        default, so a run that asks for nothing keeps the id it had before."""
        if self.is_default:
            return None
        return {"interfaces": dict(sorted(self.interfaces.items())), "solver": self.solver,
                "options": dict(self.options)}


def master_kwargs(integration):
    """The ``Master``/``preflight`` keywords of ``integration`` (none for None)."""
    return integration.master_kwargs() if integration is not None else {}


def preflight_kwargs(integration):
    return integration.preflight_kwargs() if integration is not None else {}


def parse_integration(interface_items=(), solver=None, option_items=()):
    """The CLI's ``--interface C=CS|ME`` (repeatable), ``--solver``, ``--solver-option
    KEY=VALUE`` (repeatable) -> an ``Integration``, or None when none is given."""
    if not interface_items and solver is None and not option_items:
        return None
    interfaces = {}
    for item in interface_items or ():
        component, sep, text = item.partition("=")
        component, text = component.strip(), text.strip()
        if not sep or not component or not text:
            raise ConfigError(f"--interface {item!r} must look like COMPONENT=CS or "
                              "COMPONENT=ME, e.g. plant=ME")
        if component in interfaces:
            raise ConfigError(f"--interface {component} given twice; give each component "
                              "once")
        interfaces[component] = text
    options = {}
    for item in option_items or ():
        key, sep, text = item.partition("=")
        key, text = key.strip(), text.strip()
        if not sep or not key or not text:
            raise ConfigError(f"--solver-option {item!r} must look like KEY=VALUE with KEY "
                              f"one of {', '.join(OPTIONS)}, e.g. rtol=1e-8")
        if key not in OPTIONS:
            raise ConfigError(f"--solver-option {item!r}: unknown solver option {key!r}; "
                              f"known: {', '.join(OPTIONS)}")
        if key in options:
            raise ConfigError(f"--solver-option {key} given twice; give each option once")
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not (math.isfinite(value) and value > 0):
            raise ConfigError(f"--solver-option {item!r}: {key} must be a finite number > 0 "
                              "(seconds for max_step and rk4_step)")
        options[key] = value
    if solver is not None and solver not in SOLVERS:
        raise ConfigError(f"--solver {solver!r}: unknown Model Exchange solver; choose "
                          f"{' or '.join(SOLVERS)}")
    return Integration(interfaces, DEFAULT_SOLVER if solver is None else solver, options)
