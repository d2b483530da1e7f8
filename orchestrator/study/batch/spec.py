"""Batch specs: the TOML file, validated, and its expansion into one RunConfig per run.

A spec (``docs/batch.md``) names scenarios, controllers and seeds, optionally a
``[grid]`` (cartesian product) and ``[fixed]`` values of ``COMPONENT.VARIABLE``
parameters, a system, a step, an algorithm, ``[fmus]`` to swap components and
``[integration]`` to run some through Model Exchange.
Each run's ``run_id`` comes from :func:`orchestrator.study.record.run_id`.
"""

import dataclasses
import difflib
import itertools
import math
import os
import tomllib
from collections import Counter
from dataclasses import dataclass, field
from typing import ClassVar

from plant_fmu.core.params import MAX_SEED
from plant_fmu.core.scenario import ScenarioError, load_scenario, shipped_scenarios

from ...engine.errors import ConfigError
from ...engine.integration import Integration
from ...engine.master import ALGORITHMS
from .. import kinds
from ..controllers import CONTROLLERS
from ..metrics import METRIC_COLUMNS, METRIC_UNITS
from ..parameters import COMPONENTS, SET_BY, split_address
from ..population import DRAWN, with_human
from ..record import (
    BASE_COLUMNS,
    KNOWN_PARAMETERS,
    file_digest,
    resolved_parameters,
    run_id,
    run_identity,
    run_ids_over_seeds,
)
from .summary import SUMMARY_METRICS

DATA_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "data")
SPEC_KEYS = ("scenarios", "controllers", "seeds", "grid", "fixed", "system", "step", "algorithm",
             "fmus", "integration", "study", "human_population")
REQUIRED_KEYS = ("scenarios", "controllers", "seeds")
RUNNERS = ("fmu", "in-process")
RESERVED = {address: f"{arg}s" for address, arg in SET_BY.items()}  # -> the spec key
MAX_RUNS = 1_000_000  # listed in memory (~0.3 KB each) before the first run starts
MAX_SEED_COUNT = 5_000_000


class BatchSpecError(ConfigError):
    """A batch spec is malformed: the message names the key, expected vs actual, and the fix."""


def _is_scalar(value):
    return isinstance(value, (bool, int, float, str))


def did_you_mean(names, choices):
    """' (did you mean 'controllers'?)' for the close matches of ``names`` among ``choices``."""
    close = []
    for name in names:
        close += [c for c in difflib.get_close_matches(str(name), list(choices), n=2, cutoff=0.6)
                  if c not in close]
    return f" (did you mean {', '.join(map(repr, close))}?)" if close else ""


def check_parameter(address, value, where, known_names, known=KNOWN_PARAMETERS,
                     reserved=RESERVED):
    """Validate one [grid]/[fixed] value's address and type; return the normalised value
    (``known``: {component: PARAMETERS}, ``reserved``: address -> the spec key setting it)."""
    try:
        component, variable = split_address(address)
    except ConfigError as exc:
        raise BatchSpecError(f"{where}: {exc}") from None
    if component not in COMPONENTS:
        raise BatchSpecError(f"{where}: parameter {address!r} names unknown component "
                             f"{component!r}; components: {', '.join(COMPONENTS)}")
    if address in reserved:
        raise BatchSpecError(f"{where}: {address!r} is set by the spec's "
                             f"{reserved[address]!r} key; remove it from [grid]/[fixed]")
    if not _is_scalar(value):
        raise BatchSpecError(f"{where}: {address!r} value {value!r} must be a number, a "
                             f"Boolean or a string, got {type(value).__name__}")
    if isinstance(value, str) and ("\n" in value or "\r" in value):
        raise BatchSpecError(f"{where}: {address!r} value must be a single line")
    if not known_names:
        return value
    table = known[component]
    if variable not in table:
        raise BatchSpecError(f"{where}: unknown parameter {address!r}"
                             f"{did_you_mean([variable], table)}; {component} parameters: "
                             f"{', '.join(n for n in table if f'{component}.{n}' not in reserved)}")
    default = table[variable][0]
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise BatchSpecError(f"{where}: {address!r} must be a Boolean (true/false), "
                                 f"got {value!r} of type {type(value).__name__}")
    elif isinstance(default, (int, float)):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise BatchSpecError(f"{where}: {address!r} must be a number, "
                                 f"got {value!r} of type {type(value).__name__}")
        if isinstance(default, float):
            value = float(value)  # 1000 and 1000.0 are one configuration
    elif isinstance(default, str) and not isinstance(value, str):
        raise BatchSpecError(f"{where}: {address!r} must be a string, got {value!r}")
    return value


def _string_list(data, key, where):
    raw = data[key]
    if isinstance(raw, str):
        raw = [raw]
    if not isinstance(raw, list) or not raw:
        raise BatchSpecError(f"{where}: {key!r} must be a non-empty list of strings, got {raw!r}")
    for item in raw:
        if not isinstance(item, str) or not item.strip():
            raise BatchSpecError(f"{where}: every entry of {key!r} must be a non-empty string, "
                                 f"got {item!r}")
    dup = [k for k, n in Counter(raw).items() if n > 1]
    if dup:
        raise BatchSpecError(f"{where}: {key!r} lists {', '.join(map(repr, dup))} more than once")
    return tuple(raw)


def _seeds(raw, where):
    if isinstance(raw, bool) or not isinstance(raw, (int, list)):
        raise BatchSpecError(f"{where}: 'seeds' must be a count N (seeds 0..N-1) or a list of "
                             f"integers, got {raw!r} of type {type(raw).__name__}")
    if isinstance(raw, int):
        if not 1 <= raw <= MAX_SEED_COUNT:
            raise BatchSpecError(f"{where}: 'seeds' count must be in [1, {MAX_SEED_COUNT}], "
                                 f"got {raw}")
        return tuple(range(raw))
    if not raw:
        raise BatchSpecError(f"{where}: 'seeds' is an empty list; give a count or >= 1 seed")
    for s in raw:
        if isinstance(s, bool) or not isinstance(s, int) or not 0 <= s <= MAX_SEED:
            raise BatchSpecError(f"{where}: every seed must be an integer in [0, 2^31-1], "
                                 f"got {s!r}")
    dup = [s for s, n in Counter(raw).items() if n > 1]
    if dup:
        raise BatchSpecError(f"{where}: 'seeds' lists {', '.join(map(str, dup))} more than once")
    return tuple(raw)


@dataclass(frozen=True)
class ScenarioRef:
    """A spec's scenario entry: ``label`` (the CSV value), ``source`` (name or absolute path)."""

    label: str
    source: str
    content: str  # the resolved scenario as TOML, part of every run_id


def _resolve_scenario(entry, base_dir, where):
    if entry in shipped_scenarios():
        source = entry
    else:
        path = entry if os.path.isabs(entry) else os.path.join(base_dir, entry)
        if not os.path.isfile(path) and os.path.isfile(entry):
            path = entry
        if not os.path.isfile(path):
            raise BatchSpecError(
                f"{where}: scenario {entry!r} is neither a shipped scenario "
                f"({', '.join(shipped_scenarios())}) nor a file (looked in {base_dir!r})")
        source = os.path.abspath(path)
    try:
        scenario = load_scenario(source)
    except ScenarioError as exc:
        raise BatchSpecError(f"{where}: scenario {entry!r}: {exc}") from None
    return ScenarioRef(label=scenario.name, source=source, content=scenario.to_toml())


@dataclass(frozen=True)
class RunConfig:
    """One run of a batch; what a runner's ``run(cfg)`` receives.

    ``params`` holds the spec's [fixed] and [grid] values for this run
    (``COMPONENT.VARIABLE`` -> value); the controller name implies the two
    Boolean switches and ``seed`` is ``plant.seed``.
    """

    run_id: str
    scenario: str
    scenario_source: str
    controller: str
    seed: int
    params: dict = field(default_factory=dict)
    step: float | None = None
    algorithm: str = "gauss-seidel"
    system: str | None = None
    study: str = kinds.DEFAULT  # the study kind the run belongs to (orchestrator.study.kinds)
    integration: Integration | None = None  # FMI interfaces and ME solver (fmu runner)


@dataclass(frozen=True)
class BatchSpec:
    """A validated batch spec (``docs/batch.md``).

    The class attributes describe the study kind the spec belongs to
    (``orchestrator.study.kinds``); the 1D table study's are here, another kind's spec
    class overrides them.
    """

    study: ClassVar[str] = kinds.DEFAULT
    keys: ClassVar[tuple] = SPEC_KEYS
    required_keys: ClassVar[tuple] = REQUIRED_KEYS
    names_key: ClassVar[str] = "controllers"  # the spec key listing what is compared
    names: ClassVar[tuple] = tuple(CONTROLLERS)  # its allowed values, in display order
    name_label: ClassVar[str] = "controller"  # one of them, in messages
    known_parameters: ClassVar[dict] = KNOWN_PARAMETERS
    reserved: ClassVar[dict] = RESERVED
    metric_columns: ClassVar[tuple] = METRIC_COLUMNS
    metric_units: ClassVar[dict] = METRIC_UNITS
    summary_metrics: ClassVar[tuple] = SUMMARY_METRICS
    base_columns: ClassVar[tuple] = BASE_COLUMNS

    scenarios: tuple
    controllers: tuple
    seeds: tuple
    grid: tuple = ()  # ((address, (values...)), ...) in spec order
    fixed: tuple = ()  # ((address, value), ...)
    system: str | None = None
    step: float | None = None
    algorithm: str = "gauss-seidel"
    scenario_refs: tuple = ()
    fmus: tuple = ()  # ((component, absolute path), ...): FMUs that replace the system's
    integration: Integration | None = None  # [integration]: interfaces and the ME solver
    human_population: bool = False  # draw a virtual human per seed (orchestrator.study.population)

    @classmethod
    def from_dict(cls, data, where="<batch spec>", base_dir=None):
        """Validate a parsed TOML table; relative paths are taken from ``base_dir``."""
        base_dir = os.path.abspath(base_dir or os.getcwd())
        if not isinstance(data, dict):
            raise BatchSpecError(f"{where}: expected a table, got {type(data).__name__}")
        study = data.get("study", cls.study)
        if study != cls.study:
            return _study_class(study, where).from_dict(data, where, base_dir)
        unknown = sorted(set(data) - set(cls.keys))
        if unknown:
            raise BatchSpecError(f"{where}: unknown key(s) {', '.join(map(repr, unknown))}"
                                 f"{did_you_mean(unknown, cls.keys)}; "
                                 f"allowed: {', '.join(cls.keys)}")
        missing = [k for k in cls.required_keys if k not in data]
        if missing:
            raise BatchSpecError(f"{where}: missing required key(s) "
                                 f"{', '.join(map(repr, missing))}; e.g. scenarios = "
                                 f"[\"{cls.example_scenario}\"], {cls.names_key} = "
                                 f"[\"{cls.names[-1]}\"], seeds = 10")
        scenarios = _string_list(data, "scenarios", where)
        refs = tuple(cls.resolve_scenario(s, base_dir, where) for s in scenarios)
        labels = Counter(r.label for r in refs)
        clash = [name for name, n in labels.items() if n > 1]
        if clash:
            raise BatchSpecError(f"{where}: several scenarios are named {clash[0]!r}; give each "
                                 "scenario file a distinct 'name'")
        controllers = _string_list(data, cls.names_key, where)
        for c in controllers:
            if c not in cls.names:
                raise BatchSpecError(f"{where}: unknown {cls.name_label} {c!r}; "
                                     f"choose from {', '.join(cls.names)}")
        seeds = _seeds(data["seeds"], where)

        system = data.get("system")
        if system is not None:
            if not isinstance(system, str) or not system.strip():
                raise BatchSpecError(f"{where}: 'system' must be a path to an .ssp or .ssd file, "
                                     f"got {system!r}")
            path = system if os.path.isabs(system) else os.path.join(base_dir, system)
            if not os.path.exists(path):
                raise BatchSpecError(f"{where}: system {system!r} not found (looked in "
                                     f"{base_dir!r})")
            system = os.path.abspath(path)
        known = system is None

        grid_raw = data.get("grid", {})
        if not isinstance(grid_raw, dict):
            raise BatchSpecError(f"{where}: [grid] must be a table of \"COMPONENT.VARIABLE\" = "
                                 f"[values], got {grid_raw!r}")
        grid = []
        for address, values in grid_raw.items():
            item = f"{where}: [grid] {address!r}"
            if not isinstance(values, list):
                raise BatchSpecError(f"{item} must be a list of values, got {values!r}; a single "
                                     "value belongs in [fixed]")
            if not values:
                raise BatchSpecError(f"{item} is an empty list: the grid would have no runs; "
                                     "give at least one value or remove the key")
            norm = tuple(check_parameter(address, v, f"{where}: [grid]", known,
                                          cls.known_parameters, cls.reserved) for v in values)
            dup = [v for v, n in Counter(map(repr, norm)).items() if n > 1]
            if dup:
                raise BatchSpecError(f"{item} lists {', '.join(dup)} more than once")
            grid.append((address, norm))

        fixed_raw = data.get("fixed", {})
        if not isinstance(fixed_raw, dict):
            raise BatchSpecError(f"{where}: [fixed] must be a table of \"COMPONENT.VARIABLE\" = "
                                 f"value, got {fixed_raw!r}")
        fixed = []
        for address, value in fixed_raw.items():
            if isinstance(value, list):
                raise BatchSpecError(f"{where}: [fixed] {address!r} must be a single value, got "
                                     "a list; put swept values in [grid]")
            if address in grid_raw:
                raise BatchSpecError(f"{where}: {address!r} is in both [grid] and [fixed]; "
                                     "keep one")
            fixed.append((address, check_parameter(address, value, f"{where}: [fixed]", known,
                                                    cls.known_parameters, cls.reserved)))

        step = data.get("step")
        if step is not None:
            if isinstance(step, bool) or not isinstance(step, (int, float)) \
                    or not math.isfinite(step) or step <= 0:
                raise BatchSpecError(f"{where}: 'step' must be a number of seconds > 0, "
                                     f"got {step!r}")
            step = float(step)
        algorithm = data.get("algorithm", "gauss-seidel")
        if algorithm not in ALGORITHMS:
            raise BatchSpecError(f"{where}: 'algorithm' must be one of {', '.join(ALGORITHMS)}, "
                                 f"got {algorithm!r}")

        fmus = _fmu_table(data.get("fmus", {}), base_dir, where)
        integration = _integration_table(data.get("integration"), where)
        population = data.get("human_population", False)
        if not isinstance(population, bool):
            raise BatchSpecError(f"{where}: 'human_population' must be true or false, got "
                                 f"{population!r}")
        if population:
            taken = [a for a in DRAWN if a in grid_raw or a in fixed_raw]
            if taken:
                raise BatchSpecError(f"{where}: human_population = true draws "
                                     f"{', '.join(taken)} per seed; remove it from [grid] and "
                                     "[fixed], or set human_population = false")

        n = len(scenarios) * len(controllers) * len(seeds) * math.prod(len(v) for _, v in grid)
        if n > MAX_RUNS:
            raise BatchSpecError(f"{where}: the spec expands to {n} runs, more than {MAX_RUNS}; "
                                 "split it into several batches")
        return cls(scenarios=scenarios, controllers=controllers, seeds=seeds, grid=tuple(grid),
                   fixed=tuple(fixed), system=system, step=step, algorithm=algorithm,
                   scenario_refs=refs, fmus=fmus, integration=integration,
                   human_population=population)

    example_scenario: ClassVar[str] = "scenario1"

    @staticmethod
    def resolve_scenario(entry, base_dir, where):
        """A ``scenarios`` entry -> its :class:`ScenarioRef` (BatchSpecError when unusable)."""
        return _resolve_scenario(entry, base_dir, where)

    @staticmethod
    def resolved_parameters(controller, params, shipped_system=True):
        """Every parameter value of a run (what its run_id hashes)."""
        return resolved_parameters(controller, params, shipped_system=shipped_system)

    def runner_kind(self, runner):
        """The runner that executes this study's runs for a ``--runner`` name."""
        if self.integration is not None and runner == "in-process":
            raise BatchSpecError("[integration] (FMI interfaces, solver) applies to runs of "
                                 "the FMUs, not to the in-process runner: drop it or run the "
                                 "FMUs")
        owner = kinds.owner_of_runner(runner)
        if owner is not None and owner.name != self.study:
            raise BatchSpecError(f"runner {runner!r} runs {owner.name} specs (study = "
                                 f"\"{owner.name}\"); this spec is a {self.study} one: use "
                                 f"the {' or '.join(kinds.get(self.study).runners)} runner")
        return runner

    @property
    def n_runs(self):
        return (len(self.scenarios) * len(self.controllers) * len(self.seeds)
                * math.prod(len(v) for _, v in self.grid))

    @property
    def parameter_columns(self):
        """The CSV's parameter columns: the [grid] addresses, then the [fixed] ones."""
        return [a for a, _ in self.grid] + [a for a, _ in self.fixed]

    def to_dict(self):
        """The spec as plain data (what ``batch.json`` records), paths resolved."""
        out = {"scenarios": [r.source for r in self.scenario_refs] or list(self.scenarios),
               "controllers": list(self.controllers), "seeds": list(self.seeds),
               "grid": {a: list(v) for a, v in self.grid}, "fixed": dict(self.fixed),
               "algorithm": self.algorithm}
        if self.system is not None:
            out["system"] = self.system
        if self.step is not None:
            out["step"] = self.step
        if self.fmus:
            out["fmus"] = dict(self.fmus)
        if self.integration is not None:
            out["integration"] = self.integration.as_config()
        if self.human_population:
            out["human_population"] = True
        return out

    def with_fmus(self, fmus, base_dir=None):
        """This spec with ``{component: path}`` swapped in (the CLI's ``--fmu``), on top of
        the spec's own ``[fmus]``."""
        extra = _fmu_table(fmus, base_dir or os.getcwd(), "--fmu")
        merged = {**dict(self.fmus), **dict(extra)}
        return dataclasses.replace(self, fmus=tuple(merged.items()))

    def runs(self, runner="fmu"):
        """Expand to RunConfigs: scenarios x controllers x grid (cartesian) x seeds."""
        system_digest = file_digest(self.system) if self.system else None
        fmu_digests = {role: file_digest(path) for role, path in self.fmus}
        integration = None if self.integration is None else self.integration.identity()
        addresses = [a for a, _ in self.grid]
        out = []
        for ref in self.scenario_refs:
            for controller in self.controllers:
                for combo in itertools.product(*(v for _, v in self.grid)):
                    params = {**dict(self.fixed), **dict(zip(addresses, combo, strict=True))}
                    resolved = self.resolved_parameters(controller, params,
                                                        shipped_system=self.system is None)
                    common = {"runner": runner, "scenario": ref.content, "controller": controller,
                              "step": self.step, "algorithm": self.algorithm,
                              "system": system_digest, "fmus": fmu_digests,
                              "integration": integration}
                    if self.human_population:  # each seed's human joins its parameters
                        per_seed = [with_human(params, seed) for seed in self.seeds]
                        ids = [run_id(run_identity(seed=seed, parameters=self.resolved_parameters(
                                   controller, p, shipped_system=self.system is None), **common))
                               for seed, p in zip(self.seeds, per_seed, strict=True)]
                    else:  # one parameter set for every seed: the JSON encoded once
                        per_seed = [params] * len(self.seeds)
                        ids = run_ids_over_seeds(run_identity(seed=None, parameters=resolved,
                                                              **common), self.seeds)
                    for seed, rid, run_params in zip(self.seeds, ids, per_seed, strict=True):
                        out.append(RunConfig(
                            run_id=rid, scenario=ref.label,
                            scenario_source=ref.source, controller=controller, seed=seed,
                            params=dict(run_params), step=self.step, algorithm=self.algorithm,
                            system=self.system, study=self.study,
                            integration=self.integration))
        return out


def _study_class(study, where):
    """The spec class of a ``study`` value (``orchestrator.study.kinds``)."""
    if study not in kinds.names():
        raise BatchSpecError(f"{where}: 'study' must be one of "
                             f"{', '.join(map(repr, kinds.names()))}, got {study!r}")
    return kinds.get(study).spec_class


def _integration_table(raw, where):
    """A spec's [integration] table -> an ``Integration`` (None when absent)."""
    if raw is None:
        return None
    if not isinstance(raw, dict):
        raise BatchSpecError(f"{where}: [integration] must be a table, e.g. interfaces = "
                             f"{{plant = \"ME\"}}, solver = \"RK4\"; got {raw!r}")
    unknown = sorted(set(raw) - {"interfaces", "solver", "options"})
    if unknown:
        raise BatchSpecError(f"{where}: [integration] has unknown key(s) "
                             f"{', '.join(map(repr, unknown))}; allowed: interfaces, solver, "
                             "options")
    for key in ("interfaces", "options"):
        if not isinstance(raw.get(key, {}), dict):
            raise BatchSpecError(f"{where}: [integration] {key} must be a table, got "
                                 f"{raw[key]!r}")
    unknown = sorted(set(raw.get("interfaces", {})) - set(COMPONENTS))
    if unknown:
        raise BatchSpecError(f"{where}: [integration] interfaces names unknown component "
                             f"{unknown[0]!r}; components: {', '.join(COMPONENTS)}")
    try:
        return Integration(**raw)
    except ConfigError as exc:
        raise BatchSpecError(f"{where}: [integration]: {exc}") from None


def _fmu_table(raw, base_dir, where):
    """A spec's [fmus] table (or the CLI's --fmu): component -> FMU file, checked to exist."""
    if not isinstance(raw, dict):
        raise BatchSpecError(f"{where}: [fmus] must be a table of component = \"PATH\", "
                             f"got {raw!r}")
    out = []
    for role, path in raw.items():
        if role not in COMPONENTS:
            raise BatchSpecError(f"{where}: [fmus] names unknown component {role!r}; "
                                 f"components: {', '.join(COMPONENTS)}")
        if not isinstance(path, str) or not path.strip():
            raise BatchSpecError(f"{where}: [fmus] {role} must be a path to an .fmu file, "
                                 f"got {path!r}")
        full = path if os.path.isabs(path) else os.path.join(base_dir, path)
        if not os.path.isfile(full):
            raise BatchSpecError(f"{where}: FMU for {role!r} not found: {path!r} (looked in "
                                 f"{base_dir!r})")
        out.append((role, os.path.abspath(full)))
    return tuple(out)


def resolve_spec_path(spec):
    """A spec argument: a file path, or the name of a spec shipped in orchestrator/study/data."""
    if os.path.isfile(spec):
        return spec
    shipped = os.path.join(DATA_DIR, f"{spec}_batch.toml")
    if os.sep not in spec and os.path.isfile(shipped):
        return shipped
    names = sorted(f[:-len("_batch.toml")] for f in os.listdir(DATA_DIR)
                   if f.endswith("_batch.toml"))
    raise BatchSpecError(f"batch spec {spec!r} not found: not a file, nor a shipped spec "
                         f"({', '.join(names)})")


def shipped_fixed(name):
    """The ``[fixed]`` parameters of the shipped spec ``name`` (a profile such as
    ``robot_drives``), as a dict."""
    return dict(load_spec(resolve_spec_path(name)).fixed)


MAX_SPEC_BYTES = 1_000_000


def read_toml_file(path, what="batch spec", error=BatchSpecError):
    """A TOML file as a dict, read defensively: every way it can be unusable (unreadable,
    larger than 1 MB, not UTF-8, not TOML, nested too deeply) is one ``error`` naming it."""
    try:
        with open(path, "rb") as fh:
            raw = fh.read(MAX_SPEC_BYTES + 1)
    except OSError as exc:
        raise error(f"cannot read {what} {path!r}: {exc.strerror or exc}") from None
    if len(raw) > MAX_SPEC_BYTES:
        raise error(f"{what} {path!r} is larger than {MAX_SPEC_BYTES // 1_000_000} MB")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{what} {path!r} is not UTF-8 text (byte {exc.start}); save it as "
                    "UTF-8") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{what} {path!r} is not valid TOML: {exc}") from None
    except RecursionError:
        raise error(f"{what} {path!r} is nested too deeply to be a {what}") from None


def load_spec(path):
    """Read and validate a batch spec file (or a shipped spec name such as ``default``)."""
    path = resolve_spec_path(path)
    data = read_toml_file(path)
    return BatchSpec.from_dict(data, where=path, base_dir=os.path.dirname(os.path.abspath(path)))

