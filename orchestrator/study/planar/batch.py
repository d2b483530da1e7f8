"""The planar study in the batch engine: its spec, its run_id, its runners, its metrics.

A planar spec is a batch spec (``docs/batch.md``) with ``study = "planar"``::

    study = "planar"
    scenarios = ["straight", "lateral", "random:7"]  # planar or 1D names, random:SEED, files
    strategies = ["per-axis", "caster", "classifier"]
    seeds = 10
    [fixed]                                          # optional, planar parameters
    "plant.tau_h_max" = 10.0

``strategies`` takes the place of ``controllers``: the runs' ``controller`` (in
:class:`~orchestrator.study.batch.spec.RunConfig` and in ``metrics.csv``) is the
strategy. Every channel runs the thesis's full controller (VIC+IFC) unless
``controller.variable_impedance`` / ``controller.internal_force_control`` are set in
``[grid]``/``[fixed]``. The spec runs the shipped planar system
(``data/planar_table.ssp``): ``system``, ``step`` and ``algorithm`` are refused;
``[fmus]`` (or ``--fmu``) swaps its FMUs. The runners are ``planar-fmu`` (the FMUs
through the master, reusing reset instances as the 1D FMU runner does) and
``planar-in-process`` (the cores); ``phri-cosim batch`` picks them for the ``fmu``
and ``--in-process`` flags. The metric columns are the planar metrics
(``orchestrator.study.planar.metrics``).
"""

import json
import os
from typing import ClassVar

from controller_fmu.core.planar import PARAMETERS as CONTROLLER_PARAMETERS
from controller_fmu.core.planar import STRATEGIES
from plant_fmu.core.errors import ScenarioError
from plant_fmu.core.planar import PARAMETERS as PLANT_PARAMETERS
from plant_fmu.core.planar.generate import PREFIX as RANDOM_PREFIX
from plant_fmu.core.planar.scenario import load_planar_scenario, shipped_planar_scenarios
from plant_fmu.core.scenario import shipped_scenarios

from ..batch.runners import FMURunner
from ..batch.spec import SPEC_KEYS, BatchSpec, BatchSpecError, ScenarioRef
from ..controllers import controller_switches
from ..errors import translate_core_errors
from .inprocess import DEFAULT_CONTROLLER, build_planar_cores, run_planar_in_process
from .metrics import PLANAR_METRIC_COLUMNS, PLANAR_METRIC_UNITS, planar_metrics_from_timeseries
from .system import SSP

RUNNERS = {"fmu": "planar-fmu", "in-process": "planar-in-process"}  # CLI flag -> planar runner
UNSUPPORTED = {
    "system": "a planar batch runs the shipped planar system; swap its FMUs with [fmus]",
    "step": "the planar cores step at the controller period controller.Ts",
    "algorithm": "a planar batch runs Gauss-Seidel, controller first",
    "controllers": "a planar spec lists 'strategies' (per-axis, caster, classifier, blend, "
                   "partner); every channel runs VIC+IFC unless [fixed] sets "
                   "controller.variable_impedance / "
                   "controller.internal_force_control",
    "human_population": "the population of virtual humans is drawn for the 1D table study; "
                        "a planar spec keeps the planar human's own parameters",
}
SUMMARY_METRICS = ("ISE", "ISE_theta", "F_h_avg", "tau_h_avg", "F_int_avg", "tau_int_avg",
                   "E_h", "E_r", "efficiency", "final_pos_err", "final_theta_err", "path_dev",
                   "diverged", "success")
BASE_COLUMNS = ("run_id", "scenario", "controller", "seed", *PLANAR_METRIC_COLUMNS, "status")


def scenario_content(scenario):
    """A planar scenario as canonical JSON: what its runs' run_ids hash."""
    return json.dumps({"name": scenario.name, "description": scenario.description,
                       "duration": scenario.duration,
                       "waypoints": [list(w) for w in scenario.waypoints]},
                      sort_keys=True, separators=(",", ":"))


def _resolve_planar_scenario(entry, base_dir, where):
    shipped = set(shipped_planar_scenarios()) | set(shipped_scenarios())
    if entry in shipped or entry.startswith(RANDOM_PREFIX):
        source = entry  # a shipped name or a seeded random task, random:SEED
    else:
        path = entry if os.path.isabs(entry) else os.path.join(base_dir, entry)
        if not os.path.isfile(path) and os.path.isfile(entry):
            path = entry
        if not os.path.isfile(path):
            raise BatchSpecError(
                f"{where}: scenario {entry!r} is neither a shipped scenario "
                f"({', '.join(sorted(shipped))}) nor a file (looked in {base_dir!r})")
        source = os.path.abspath(path)
    try:
        scenario = load_planar_scenario(source)
    except ScenarioError as exc:
        raise BatchSpecError(f"{where}: scenario {entry!r}: {exc}") from None
    return ScenarioRef(label=scenario.name, source=source, content=scenario_content(scenario))


class PlanarBatchSpec(BatchSpec):
    """A validated planar batch spec: strategies x scenarios x grid x seeds."""

    study: ClassVar[str] = "planar"
    keys: ClassVar[tuple] = tuple(k for k in SPEC_KEYS if k not in UNSUPPORTED) + ("strategies",)
    required_keys: ClassVar[tuple] = ("study", "scenarios", "strategies", "seeds")
    names_key: ClassVar[str] = "strategies"
    names: ClassVar[tuple] = STRATEGIES
    name_label: ClassVar[str] = "strategy"
    known_parameters: ClassVar[dict] = {"plant": PLANT_PARAMETERS,
                                        "controller": CONTROLLER_PARAMETERS}
    reserved: ClassVar[dict] = {"plant.seed": "seeds", "plant.scenario": "scenarios",
                                "controller.strategy": "strategies"}
    metric_columns: ClassVar[tuple] = PLANAR_METRIC_COLUMNS
    metric_units: ClassVar[dict] = PLANAR_METRIC_UNITS
    summary_metrics: ClassVar[tuple] = SUMMARY_METRICS
    base_columns: ClassVar[tuple] = BASE_COLUMNS
    example_scenario: ClassVar[str] = "lateral"

    @classmethod
    def from_dict(cls, data, where="<batch spec>", base_dir=None):
        if isinstance(data, dict):
            for key, why in UNSUPPORTED.items():
                if key in data:
                    raise BatchSpecError(f"{where}: {key!r} is not a key of a planar spec "
                                         f"(study = \"planar\"): {why}")
        return super().from_dict(data, where, base_dir)

    @staticmethod
    def resolve_scenario(entry, base_dir, where):
        return _resolve_planar_scenario(entry, base_dir, where)

    @staticmethod
    def resolved_parameters(controller, params, shipped_system=True):
        """Every planar parameter value of a run: the cores' defaults, the VIC+IFC switches,
        the strategy and the spec's values on top."""
        values = {f"plant.{n}": spec[0] for n, spec in PLANT_PARAMETERS.items()
                  if n not in ("seed", "scenario")}
        values.update({f"controller.{n}": spec[0] for n, spec in CONTROLLER_PARAMETERS.items()
                       if n != "strategy"})
        values.update({f"controller.{k}": v
                       for k, v in controller_switches(DEFAULT_CONTROLLER).items()})
        values["controller.strategy"] = controller
        return {**values, **dict(params or {})}

    def runner_kind(self, runner):
        if runner in RUNNERS.values():
            return runner
        if runner in RUNNERS:
            return RUNNERS[runner]
        if ":" in runner:
            return runner  # a plug-in run function gets the planar RunConfigs
        raise BatchSpecError(f"runner {runner!r} does not run a planar spec; use "
                             f"{', '.join(RUNNERS)} (or {', '.join(RUNNERS.values())})")

    def to_dict(self):
        return {"study": self.study, "strategies": list(self.controllers),
                **{k: v for k, v in super().to_dict().items() if k != "controllers"}}


def table_length(cfg):
    """The plant's table length L of a run (m): the moment arm of the planar metrics."""
    return float(cfg.params.get("plant.L", PLANT_PARAMETERS["L"][0]))


def table_width(cfg):
    """The plant's table width W of a run (m): the corners of the success measures."""
    return float(cfg.params.get("plant.W", PLANT_PARAMETERS["W"][0]))


def planar_run_metrics(df, cfg):
    """The planar metrics of one batch run's time series."""
    return planar_metrics_from_timeseries(df, table_length(cfg), W=table_width(cfg))


class PlanarInProcessRunner:
    """Steps the planar cores directly (``run_planar_in_process``), no FMI."""

    name = "planar-in-process"

    def run(self, cfg):
        return run_planar_in_process(cfg.scenario_source, cfg.controller, cfg.seed, cfg.params)

    def close(self):
        pass


def _scenario_value(source):
    """What the plant FMU's ``scenario`` gets: a name as it is, a file as its text (an FMU
    is given no file paths)."""
    if os.path.isfile(source):
        with open(source, encoding="utf-8") as fh:
            return fh.read()
    return source


@translate_core_errors
def configure_planar(cfg, fmus=None, loaded=None, preflight_cache=None):
    """(system, pre-flight report, step, start, stop) of one planar run on the shipped
    planar system; a bad parameter or scenario fails with the core's message first.
    ``loaded``: that system as ``load_system(SSP, fmus)`` read it (a run host reads it
    once); a copy of it is configured, pre-flight-checked with ``preflight_cache`` (a
    ``PreflightCache``, the host's) when given."""
    from ...engine.preflight import preflight
    from ...engine.simulate import bind_parameters, experiment_times, load_system

    plant, _ = build_planar_cores(cfg.scenario_source, cfg.controller, cfg.seed, cfg.params)
    system = load_system(SSP, fmus) if loaded is None else loaded.copy()
    values = {"plant.scenario": _scenario_value(cfg.scenario_source), "plant.seed": int(cfg.seed),
              "controller.strategy": cfg.controller,
              **{f"controller.{k}": v for k, v in controller_switches(DEFAULT_CONTROLLER).items()},
              **dict(cfg.params)}
    user = bind_parameters(system, values)
    h, t0, t1 = experiment_times(system, stop_time=plant.scenario.duration)
    report = preflight(system, step=h, start=t0, stop=t1, algorithm="gauss-seidel",
                       user_parameters=user, cache=preflight_cache)
    return system, report, h, t0, t1


class PlanarFMURunner(FMURunner):
    """TableHumanPlant2D.fmu and HapticController2D.fmu through the master: the 1D FMU
    runner (pinned FMU hashes, reset instances reused, the spool) on the planar system."""

    name = "planar-fmu"

    def _system_source(self):
        return SSP

    @staticmethod
    def _configure(cfg, system, fmus, loaded=None, preflight_cache=None):
        return configure_planar(cfg, fmus, loaded, preflight_cache)


def planar_runner_spec(runner, spec, ship=False):
    """(kind, options) for the run hosts and the FMUs for batch.json (``run.runner_spec``)."""
    if runner == "planar-in-process":
        if spec.fmus:
            raise BatchSpecError("[fmus] and --fmu need the FMU runner; drop --in-process")
        return ("planar-in-process", {}), {}
    options, fmus = PlanarFMURunner.prepare(spec, ship=ship)
    return ("planar-fmu", options), fmus

