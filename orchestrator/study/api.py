"""The Python API: ``orchestrator.run(...)`` runs one co-simulation and returns a ``RunResult``.

    >>> import orchestrator
    >>> result = orchestrator.run("scenario1", "VIC+IFC", seed=3)      # doctest: +SKIP
    >>> result.timeseries["plant.x"].iloc[-1], result.metrics["efficiency"]  # doctest: +SKIP

A run: read the system (default: the shipped ``table_transport.ssp``), swap FMUs
(``fmus={"plant": path}``), bind the scenario (``plant.scenario``), the seed
(``plant.seed``), the controller's two switches and ``params``
(``{"controller.b0": 25.0}``) on top of the SSD's own bindings, run the
pre-flight check, optionally export the configured system as an ``.ssp``, step
the FMUs with the chosen master algorithm, record, compute the metrics, and
write ``timeseries.csv`` (+ ``.parquet``), ``metrics.csv`` and ``run.json``
when ``out`` is given.

When an FMU fails, the run stops with an ``FMUError`` naming the FMU, the call and
the time; the rows recorded before are written (run.json ``"complete": false``,
metrics.csv ``status`` = the error message) and the partial ``RunResult`` is
attached to the exception as ``exc.result``.
"""

import contextlib
import json
import math
import os
import time as _time

from ..engine import outdir, spool
from ..engine.errors import ConfigError
from ..engine.integration import master_kwargs
from ..engine.lazylog import Logger
from ..engine.paths import pure
from ..engine.recording import (
    CSV_NAME,
    PARQUET_NAME,
    PARTIAL_NAME,
    CsvStream,
    every_row,
    kept,
    read_timeseries,
    write_csv,
    write_csv_records,
    write_parquet,
    write_timeseries,
)
from ..engine.records import field, record
from ..engine.simulate import output_every
from .controllers import CONTROLLERS, controller_switches
from .core_params import check_core_parameters, read_scenario
from .errors import translate_core_errors
from .metrics import METRIC_COLUMNS, METRIC_INPUTS, compute_metrics
from .parameters import by_component, check_not_set_by_run
from .record import (
    drop_prefetched,
    file_digest,
    json_number,
    metric_units,
    metrics_row,
    package_versions,
    prefetch_versions,
    resolved_parameters,
    run_id,
    run_identity,
)

log = Logger(__name__)

PLANT, CONTROLLER = "plant", "controller"
METRICS_NAME = "metrics.csv"
UNITS_NAME = "metrics.units.json"
RUN_JSON = "run.json"
FAILED_NAME = "FAILED"
STREAM_NAME = "timeseries.csv.part"  # a streamed run's rows until it ends
OUTPUT_FILES = (CSV_NAME, PARQUET_NAME, METRICS_NAME, UNITS_NAME)


class RunResult:
    """One run: the recorded time series, its metrics and how it was made.

    ``timeseries`` is a pandas DataFrame, made on first access: from the recorded table
    (``source`` a callable returning the DataFrame) or read back from the CSV a streamed
    run wrote (the numbers round-trip to the same bits). A run that does not ask for it
    never imports pandas.
    """

    def __init__(self, timeseries=None, metrics=None, status="ok", complete=True, error=None,
                 config=None, fmus=None, bindings=None, preflight=None, run_id="",
                 elapsed_s=float("nan"), files=None, *, source=None, rows=None, units=None):
        self._frame = timeseries
        self._source = source
        self._rows = rows
        self._units = None if units is None else dict(units)
        self.metrics = metrics if metrics is not None else {}
        self.status = status
        self.complete = complete
        self.error = error
        self.config = config if config is not None else {}
        self.fmus = fmus if fmus is not None else {}
        self.bindings = bindings if bindings is not None else {}
        self.preflight = preflight if preflight is not None else []
        self.run_id = run_id
        self.elapsed_s = elapsed_s
        self.files = files if files is not None else []
        self.streamed = None  # the path of the CSV a streamed run wrote as it ran
        self.output = {}  # how the time series was written (run.json "output")

    @property
    def timeseries(self):
        if self._frame is None and self._source is not None:
            self._frame = self._source()
            if self._units is not None:
                self._frame.attrs["units"] = dict(self._units)
        return self._frame

    @timeseries.setter
    def timeseries(self, df):
        self._frame, self._source, self._rows = df, None, None

    @property
    def rows(self):
        """Rows of the time series (without building the DataFrame)."""
        if self._frame is not None or self._rows is None:
            return 0 if self.timeseries is None else len(self.timeseries)
        return self._rows

    @property
    def units(self):
        if self._units is not None:
            return dict(self._units)
        return dict(self.timeseries.attrs.get("units", {}))

    def metrics_row(self):
        cfg = self.config
        return metrics_row(self.run_id, cfg.get("scenario"), cfg.get("controller"),
                           cfg.get("seed"), self.metrics, self.status, cfg.get("params") or {})

    def metrics_frame(self):
        """The one-row metrics table of metrics.csv (a DataFrame)."""
        import pandas as pd

        return pd.DataFrame([self.metrics_row()])

    def run_record(self):
        """What run.json holds."""
        err = None
        if self.error is not None:
            err = {"type": type(self.error).__name__, "message": str(self.error),
                   "component": getattr(self.error, "component", None),
                   "call": getattr(self.error, "call", None),
                   "time": getattr(self.error, "time", None),
                   "status": getattr(self.error, "status", None)}
        return {"run_id": self.run_id, "status": self.status, "complete": self.complete,
                "rows": int(self.rows), "error": err, "config": self.config,
                "fmus": self.fmus, "bindings": self.bindings, "units": self.units,
                "metrics": {k: json_number(v) for k, v in self.metrics.items()},
                "metric_units": metric_units(),
                "preflight": self.preflight, "versions": package_versions(),
                "elapsed_s": self.elapsed_s, "files": self.files, "output": self.output,
                "created": _time.strftime("%Y-%m-%dT%H:%M:%S+00:00", _time.gmtime())}

    def __repr__(self):
        return (f"RunResult(run_id={self.run_id!r}, status={self.status!r}, "
                f"rows={self.rows}, scenario={self.config.get('scenario')!r}, "
                f"controller={self.config.get('controller')!r}, seed={self.config.get('seed')!r}, "
                f"ISE={self.metrics.get('ISE', float('nan')):.4g})")

    def write(self, out_dir, save_partial=False, parquet=False):
        """Write the run into ``out_dir``.

        A complete run: timeseries.csv (+ timeseries.parquet with ``parquet``),
        metrics.csv and run.json. A failed run cannot be mistaken for one: run.json
        (``"complete": false``), a ``FAILED`` file holding the error, and the rows
        recorded before the failure only as ``timeseries.partial.csv`` with
        ``save_partial``; what an earlier run left in ``out_dir`` under those names is
        removed first. A streamed run's CSV (``streamed``) is already written: it is
        moved into place (or removed). Returns ``out_dir`` (a ``str``).
        """
        with outdir.claim(out_dir, "run"):  # the API's guard (held already under the CLI)
            return self._write(os.fspath(out_dir), save_partial, parquet)

    def _write(self, out, save_partial, parquet):
        os.makedirs(out, exist_ok=True)
        join = os.path.join
        clear_outputs(out)
        streamed, self.streamed = self.streamed, None
        # CSV always, Parquet only when asked for; streamed: written chunk by chunk as the
        # master recorded, else from the table in memory
        self.output = {"timeseries": "csv", "parquet": bool(parquet and self.complete),
                       "streamed": streamed is not None}
        if self.complete:
            if streamed is not None:
                os.replace(streamed, join(out, CSV_NAME))
                self._read_back(join(out, CSV_NAME))
                self.files = [CSV_NAME]
                if parquet:
                    write_parquet(self.timeseries, join(out, PARQUET_NAME))
                    self.files.append(PARQUET_NAME)
            else:
                self.files = write_timeseries(self.timeseries, out, parquet=parquet)
            self.files += [METRICS_NAME, UNITS_NAME]
            write_csv_records(join(out, METRICS_NAME), [self.metrics_row()])
            _write_text(join(out, UNITS_NAME), json.dumps(metric_units(), indent=2) + "\n")
        else:
            _write_text(join(out, FAILED_NAME), f"{self.status}\n")
            self.files = [FAILED_NAME]
            if save_partial:
                if streamed is not None:
                    os.replace(streamed, join(out, PARTIAL_NAME))
                    self._read_back(join(out, PARTIAL_NAME))
                else:
                    df = self.timeseries
                    write_csv(join(out, PARTIAL_NAME), [str(c) for c in df.columns],
                              df.to_numpy(dtype=float))
                self.files.append(PARTIAL_NAME)
            elif streamed is not None:
                _unlink(streamed)
        self.files.append(RUN_JSON)
        _write_text(join(out, RUN_JSON),
                    json.dumps(self.run_record(), indent=2, default=str) + "\n")
        return out


    def _read_back(self, path):
        """A streamed run's table is its file: ``timeseries`` reads it on first access."""
        self._frame, self._source = None, lambda: read_timeseries(path)


def clear_outputs(out):
    """Remove what an earlier run left in ``out`` under the names a run writes."""
    for stale in (*OUTPUT_FILES, FAILED_NAME, PARTIAL_NAME):
        _unlink(os.path.join(out, stale))


def _unlink(path):
    """``Path(path).unlink(missing_ok=True)``."""
    with contextlib.suppress(FileNotFoundError):
        os.unlink(path)


def _write_text(path, text):
    """``Path(path).write_text(text)``: the locale's encoding, newlines as they are; into a
    new file: an earlier run's is removed first (a rerun into the same folder wrote
    run.json over the last one, truncated, in ~0.4 ms on ext4 here; a new one takes
    ~0.1 ms)."""
    _unlink(path)
    with open(path, "w") as fh:
        fh.write(text)


def controller_name(switches):
    """'VIC+IFC' from {'variable_impedance': True, 'internal_force_control': True}."""
    for name, sw in CONTROLLERS.items():
        if all(switches.get(k) == v for k, v in sw.items()):
            return name
    return None


# ---------------------------------------------------------------------------
# configuration

@record
class Configured:
    system: object
    user_parameters: set
    step: float
    start: float
    stop: float | None
    report: object = None
    config: dict = field(default_factory=dict)


def _scenario_duration(scenario):
    return read_scenario(scenario)[3]  # its duration


@translate_core_errors
def configure(scenario=None, controller=None, seed=None, params=None, *, system=None, fmus=None,
              algorithm="gauss-seidel", step=None, start_time=None, stop_time=None, order=None,
              fmu_dirs=(), integration=None, loaded=None, preflight_cache=None):
    """Read, configure and pre-flight-check a system; returns a ``Configured``.

    ``integration``: an ``orchestrator.engine.integration.Integration`` (the FMI interface
    per component and the Model Exchange solver); None: the master's default.
    ``loaded``: what ``load_system(system, fmus, fmu_dirs)`` returned for these same
    arguments (a batch host reads its system once); a copy of it is configured.
    ``preflight_cache``: an ``orchestrator.engine.preflight.PreflightCache`` kept with
    ``loaded``: what the pre-flight found about the system itself is not found again."""
    from ..engine.master import check_algorithm
    from ..engine.simulate import bind_parameters, check_system, experiment_times, load_system

    check_algorithm(algorithm)
    if system is None:
        from .data import SSP_FILE as source  # the shipped system
    else:
        source = pure(system)
    fmus = dict(fmus or {})
    sys_ = load_system(source, fmus, fmu_dirs) if loaded is None else loaded.copy()
    if scenario is not None and not isinstance(scenario, str):
        raise ConfigError(f"scenario must be a name, a file path or inline waypoints, "
                          f"got {scenario!r}")
    values = {}
    if scenario is not None:
        values[f"{PLANT}.scenario"] = _scenario_file_text(scenario)
    if seed is not None:
        values[f"{PLANT}.seed"] = seed
    if controller is not None:
        values.update({f"{CONTROLLER}.{var}": value
                       for var, value in controller_switches(controller).items()})
    by_component(dict(params or {}), components=tuple(sys_.components))  # names checked
    check_not_set_by_run(params, {name for name, arg in (("scenario", scenario), ("seed", seed),
                                                         ("controller", controller))
                                  if arg is not None})
    values.update(params or {})
    user = bind_parameters(sys_, values)

    # the stop time: the given one, else the scenario's end, else the system's own
    duration = None
    if scenario is not None:
        duration = _scenario_duration(values[f"{PLANT}.scenario"])
    elif sys_.experiment.stop_time is None:
        bound = sys_.components.get(PLANT)
        if bound is not None and "scenario" in bound.parameters:
            duration = _scenario_duration(bound.parameters["scenario"].value)
    if stop_time is None and duration is None and sys_.experiment.stop_time is None:
        raise ConfigError("no stop time: the system has no DefaultExperiment stopTime and no "
                          "scenario; give a scenario or stop_time")
    h, t0, t1 = experiment_times(sys_, step, start_time, stop_time, duration)

    report = check_system(sys_, h, t0, t1, algorithm, user, integration, order=order,
                          cache=preflight_cache)
    bindings = sys_.bindings()
    switches = {k.split(".", 1)[1]: v for k, v in bindings.items()
                if k.startswith(f"{CONTROLLER}.")}
    config = {
        "system": str(source),
        "scenario": scenario if scenario is not None else bindings.get(f"{PLANT}.scenario"),
        "controller": controller or controller_name(switches),
        "seed": bindings.get(f"{PLANT}.seed", seed),
        "params": dict(params or {}), "algorithm": algorithm, "step": h,
        "start_time": t0, "stop_time": t1, "order": report.order,
        "fmu_overrides": {k: str(v) for k, v in fmus.items()}, "in_process": False,
    }
    if integration is not None:
        config["integration"] = integration.as_config(report.interfaces)
    return Configured(sys_, user, h, t0, t1, report, config)


def _scenario_file_text(scenario):
    """A scenario file path is read and passed inline (FMUs get no file paths); names and
    inline waypoints go as they are."""
    if scenario.endswith(".toml") and os.path.isfile(scenario):
        # the file's own errors name it: size, encoding, TOML
        read_scenario(scenario)
        with open(scenario, encoding="utf-8") as fh:
            return fh.read()
    return scenario


def export_configured(cfg, path, ssv=False):
    """Write the configured system, FMUs included, with connectors from the FMUs."""
    from ..engine.ssp import Connector, write_ssp

    sys_ = cfg.system.copy()
    for name, comp in sys_.components.items():
        model = cfg.report.models[name]
        comp.connectors = [Connector(v.name, v.causality,
                                     "Integer" if v.type == "Enumeration" else v.type,
                                     model.unit(v))
                           for v in model.md.modelVariables if v.causality in ("input", "output")]
        # only the bindings the FMU accepts (the others were reported and skipped)
        accepted = cfg.report.start_values.get(name, {})
        comp.parameters = {k: p for k, p in comp.parameters.items() if k in accepted}
    return write_ssp(sys_, path, include_fmus=True, ssv=ssv)


@translate_core_errors
def check(scenario=None, controller=None, seed=None, params=None, **kwargs):
    """Only the pre-flight check: the ``PreflightReport`` (nothing is run)."""
    return configure(scenario, controller, seed, params, **kwargs).report


def _run_id(runner, scenario, controller, seed, params, *, system=None, fmus=None, step=None,
            algorithm="gauss-seidel", start_time=None, stop_time=None, integration=None,
            input_file=None):
    """The run's id (``orchestrator.study.record``), the same as a batch gives the same run."""
    from plant_fmu.core.errors import ScenarioError
    from plant_fmu.core.scenario_text import scenario_toml

    try:
        content = scenario_toml(*read_scenario(scenario)) if scenario is not None else None
    except ScenarioError:
        content = scenario  # a third-party plant's own scenario value
    parameters = resolved_parameters(controller, params, shipped_system=system is None)
    identity = run_identity(
        runner=runner, scenario=content, controller=controller, seed=seed,
        parameters=parameters, step=step, algorithm=algorithm, start_time=start_time,
        stop_time=stop_time, system=file_digest(system) if system is not None else None,
        fmus={role: file_digest(path) for role, path in (fmus or {}).items()},
        integration=integration.identity() if integration is not None else None,
        input_file=file_digest(input_file) if input_file is not None else None)
    return run_id(identity)


def _metrics(df, complete):
    """The run's metrics from a time-series DataFrame (see :func:`metrics_of`)."""
    return metrics_of(df.columns, len(df), complete, lambda name: df[name])


def metrics_of(columns, rows, complete, column):
    """The run's metrics from ``column(name)`` (an array of the recorded rows); NaN for a
    failed run, and, with a warning naming them, when the plant does not have the
    variables the metrics need (a third-party plant)."""
    columns = set(columns)
    missing = [f"{PLANT}.{v}" for v in METRIC_INPUTS if f"{PLANT}.{v}" not in columns]
    if missing:
        log.warning("no metrics: the time series lacks %s (the metrics of docs/batch.md need "
                    "the plant outputs %s)", ", ".join(missing), ", ".join(METRIC_INPUTS))
    if not complete or rows < 2 or missing:
        return {k: float("nan") for k in METRIC_COLUMNS}
    return compute_metrics(column("time"), *(column(f"{PLANT}.{v}") for v in METRIC_INPUTS))


def _with_metric_inputs(record, models):
    """``record`` plus the plant outputs the metrics need (when the plant has them)."""
    if record is None:
        return None
    record = list(record)
    plant = models.get(PLANT)
    for name in METRIC_INPUTS:
        address = f"{PLANT}.{name}"
        if address not in record and plant is not None and plant.variable(name) is not None:
            record.append(address)
    return record


@translate_core_errors
def run(scenario=None, controller=None, seed=None, params=None, *, system=None, fmus=None,
        algorithm="gauss-seidel", step=None, start_time=None, stop_time=None, order=None,
        record=None, output_interval=None, in_process=False, out=None, export_ssp=None,
        save_partial=False, fmu_dirs=(), logging_on=True, integration=None, input_file=None,
        parquet=False, stream=False):
    """Run one co-simulation; returns a ``RunResult`` (see the module docstring).

    Parameters
    ----------
    scenario : str, optional
        Shipped scenario name, TOML file or inline waypoints (``plant.scenario``);
        default: the system's binding.
    controller : {'SIC', 'VIC', 'SIC+IFC', 'VIC+IFC'}, optional
        Sets ``controller.variable_impedance`` and ``controller.internal_force_control``.
    seed : int, optional
        ``plant.seed``.
    params : dict, optional
        ``{"COMPONENT.VARIABLE": value}``, applied last.
    system : path, optional
        ``.ssp``, ``.ssd`` or directory; default the shipped ``table_transport.ssp``.
    fmus : dict, optional
        ``{"plant": path}``: replace a component's FMU.
    algorithm : {'gauss-seidel', 'jacobi'}
    step : float, optional
        Communication step h (s); default the system's, else 0.01.
    start_time, stop_time : float, optional
        Start and stop time (s); default the system's start (else 0) and the scenario's
        end (else the system's DefaultExperiment stop time).
    order : list, optional
        Gauss-Seidel component order instead of the one from the connection graph.
    record : list, optional
        ``COMPONENT.VARIABLE`` names to record; default every numeric output. The plant
        outputs the metrics need are recorded too.
    output_interval : float, optional
        Keep one recorded row every ``output_interval`` s (a multiple of ``step``); the
        metrics are computed from every communication point all the same.
    in_process : bool
        Step the pure-Python cores instead (``orchestrator.study.inprocess``).
    out : path, optional
        Write timeseries.csv, metrics.csv and run.json there (see ``RunResult.write``).
    parquet : bool
        With ``out``: write timeseries.parquet too (needs pandas and pyarrow).
    stream : bool
        With ``out``, FMU runs: write the rows to timeseries.csv as they are made, a chunk
        at a time, so memory does not grow with the duration; ``result.timeseries`` then
        reads the file back (the same bits). Without it the table stays in memory.
    export_ssp : path, optional
        Also write the configured system (FMUs included) as an ``.ssp``.
    save_partial : bool
        With ``out``: keep a failed run's rows as ``timeseries.partial.csv``.
    fmu_dirs : sequence of paths
        Where FMU files missing next to the system are looked for first.
    logging_on : bool
        Route the FMUs' log messages to Python logging (``orchestrator.engine.fmu``).
    integration : Integration, optional
        ``orchestrator.engine.integration.Integration(interfaces={"plant": "ME"},
        solver="RK4", options={"rk4_step": 1e-3})``: the FMI interface per component and
        the Model Exchange solver; default CoSimulation where the FMU has it, else
        ModelExchange with CVode.
    input_file : path, optional
        A CSV of inputs no connection drives (``orchestrator.engine.inputs``: time, then
        ``COMPONENT.INPUT`` columns); FMU runs only.

    Raises
    ------
    ConfigError
        Bad input (a parameter, a scenario, a flag contradicting another); nothing ran.
    PreflightError
        The system failed the pre-flight check (a ConfigError).
    FMUError
        An FMU failed during the run; ``exc.result`` holds the partial ``RunResult``.
    """
    t_wall = _time.perf_counter()
    if in_process:
        _check_in_process_options(integration, start_time=start_time, stop_time=stop_time,
                                  order=order, record=record, input_file=input_file)
        result = _run_in_process(scenario, controller, seed, params, system=system, fmus=fmus,
                                 algorithm=algorithm, step=step, export_ssp=export_ssp)
    else:
        if out is not None:  # run.json's versions: their processes run beside the run
            prefetch_versions()
        try:
            cfg = configure(scenario, controller, seed, params, system=system, fmus=fmus,
                            algorithm=algorithm, step=step, start_time=start_time,
                            stop_time=stop_time, order=order, fmu_dirs=fmu_dirs,
                            integration=integration)
            result = _run_fmus(cfg, record=record, output_interval=output_interval,
                               export_ssp=export_ssp, logging_on=logging_on,
                               integration=integration, input_file=input_file,
                               stream_to=out if stream and out is not None else None)
            result.run_id = _run_id("fmu", cfg.config["scenario"], cfg.config["controller"],
                                    cfg.config["seed"], params, system=system, fmus=fmus,
                                    step=step, algorithm=algorithm, start_time=start_time,
                                    stop_time=stop_time, integration=integration,
                                    input_file=input_file)
        except BaseException:
            drop_prefetched()  # no run.json from here: its git status is not read
            raise
    if not math.isfinite(result.elapsed_s):
        result.elapsed_s = _time.perf_counter() - t_wall
    if out is not None:
        result.write(out, save_partial=save_partial, parquet=parquet)
    if result.error is not None:
        result.error.result = result
        raise result.error
    return result


def _check_in_process_options(integration, **fmu_only):
    """ConfigError for an option of :func:`run` that only a run of the FMUs takes."""
    if integration is not None:
        raise ConfigError("integration= (FMI interfaces, solver) applies to FMU runs: the "
                          "in-process runner steps the Python cores without FMI; drop "
                          "in_process or integration",
                          cli_message="--interface, --solver and --solver-option apply "
                                      "to FMU runs only: the in-process runner steps the "
                                      "Python cores without FMI; drop --in-process or "
                                      "them")
    bad = [k for k, v in fmu_only.items() if v is not None]
    if bad:
        raise ConfigError(f"the in-process runner runs the whole scenario and records "
                          f"everything: drop {', '.join(bad)} or run the FMUs")


def _run_fmus(cfg, *, record, output_interval, export_ssp, logging_on, integration,
              input_file, stream_to=None):
    """Step a configured system's FMUs with the master; the ``RunResult`` (without its
    run_id), complete or not: a failed run carries its error. ``stream_to``: a directory
    the rows are written to as they are made (``RunResult.streamed``)."""
    from ..engine.master import Master

    report = cfg.report
    for w in report.warnings:
        log.warning("pre-flight: %s: %s: %s", w.item, w.check, w.detail)
    report.raise_for_errors()
    check_core_parameters(report.models, report.start_values)
    if export_ssp is not None:
        export_configured(cfg, export_ssp)
        cfg.config["exported_ssp"] = str(export_ssp)
    models = report.models
    every = output_every(output_interval, cfg.step)
    sinks = []
    last_step = {}  # the master's last, shorter step (no reference to the master: no cycle)

    def streaming_recorder(columns, n_rows, units=None, order=None):
        os.makedirs(stream_to, exist_ok=True)
        # the row at the stop time after a last, shorter step is kept too
        sinks.append(CsvStream(os.path.join(stream_to, STREAM_NAME), order, every,
                               final_row=n_rows - 1 if last_step["s"] else None))
        keep = ["time", *(f"{PLANT}.{v}" for v in METRIC_INPUTS)]
        return spool.stream_recorder(columns, n_rows, units=units, order=order,
                                     sink=sinks[-1], keep=keep)

    signals = None  # no input file
    if input_file is not None:
        from ..engine.inputs import system_inputs

        signals = system_inputs(input_file, cfg.system, models)
    master = Master(cfg.system, models, report.start_values, algorithm=cfg.config["algorithm"],
                    step=cfg.step, start=cfg.start, stop=cfg.stop, order=report.order,
                    record=_with_metric_inputs(record, models), logging_on=logging_on,
                    inputs=signals,
                    recorder_factory=streaming_recorder if stream_to is not None else None,
                    **master_kwargs(integration))
    master.interrupt_result = True  # an interrupted run is written, then raised
    spool.describe(["time", *master.recorded], every)  # for a run host that dies
    last_step["s"] = master.last
    try:
        res = master.run()
    finally:
        for sink in sinks:
            sink.close()
    if input_file is not None:
        cfg.config["input_file"] = str(input_file)
    cfg.config.update(order=res.order, n_steps=res.n_steps, steps_done=res.steps_done,
                      init_rounds=res.init_rounds, output_interval=output_interval,
                      loop=res.loop)
    rec = res.recorder
    status = "ok" if res.complete else (str(res.error).splitlines()[0] if res.error
                                        else "incomplete")
    # the metrics use every communication point; the table keeps one in `every`
    metrics = metrics_of(rec.columns, rec.rows, res.complete, rec.column)
    units = {c: rec.units.get(c, "") for c in rec.order}
    common = {"status": status, "complete": res.complete, "error": res.error,
              "config": cfg.config, "fmus": {n: m.info() for n, m in models.items()},
              "bindings": cfg.system.bindings(), "preflight": report.as_list(),
              "elapsed_s": res.elapsed_s, "units": units}
    if rec.streaming:
        result = RunResult(None, metrics, rows=sinks[0].rows, **common)
        result.streamed = sinks[0].path
        return result
    final = res.final_row if every > 1 else None
    return RunResult(None, metrics, source=lambda: every_row(rec.frame(), every, final),
                     rows=len(kept(0, rec.rows, every, final)), **common)


def _run_in_process(scenario, controller, seed, params, *, system, fmus, algorithm, step,
                    export_ssp):
    from controller_fmu.core import OUTPUT_UNITS as C_UNITS
    from plant_fmu.core import OUTPUT_UNITS as P_UNITS

    from .inprocess import check_supported, run_in_process

    check_supported({"system": system is not None, "fmus": bool(fmus),
                     "algorithm": algorithm != "gauss-seidel",
                     "export_ssp": export_ssp is not None})
    scenario = "scenario1" if scenario is None else scenario
    controller = "VIC+IFC" if controller is None else controller
    seed = 0 if seed is None else seed
    t = _time.perf_counter()
    check_not_set_by_run(params, {"scenario", "seed", "controller"})
    df = run_in_process(scenario, controller, seed, dict(params or {}), step)
    elapsed = _time.perf_counter() - t
    units = {"time": "s", **{f"{PLANT}.{k}": v for k, v in P_UNITS.items()},
             **{f"{CONTROLLER}.{k}": v for k, v in C_UNITS.items()}}
    df.attrs["units"] = {c: units.get(c, "") for c in df.columns}
    config = {"system": None, "scenario": scenario,
              "controller": controller, "seed": seed, "params": dict(params or {}),
              "algorithm": "gauss-seidel", "step": float(df["time"].iloc[1] - df["time"].iloc[0]),
              "start_time": 0.0, "stop_time": float(df["time"].iloc[-1]), "in_process": True}
    result = RunResult(df, _metrics(df, True), config=config, elapsed_s=elapsed)
    result.run_id = _run_id("in-process", scenario, controller, seed, params, step=step)
    return result
