"""``phri-cosim simulate SYSTEM``: any SSP system of FMI 2.0 CS or ME FMUs, end to end
(``orchestrator.engine.simulate``); writes DIR/timeseries.csv and DIR/run.json."""

from ..engine import outdir
from .flags import add_force_flag, add_simulation_flags, watched


def add_parser(subparsers):
    p = subparsers.add_parser("simulate",
                              help="run any SSP system of FMI 2.0 CS or ME FMUs (the engine)",
                              description="Run an SSP system of FMI 2.0 Co-Simulation or Model "
                                          "Exchange FMUs with the master: pre-flight, stepping, "
                                          "recording. Writes "
                                          "DIR/timeseries.csv and DIR/run.json.")
    p.add_argument("system", metavar="SYSTEM",
                   help=".ssp archive, .ssd file or directory, or one FMU (MODEL.fmu, like "
                        "fmpy simulate: the DefaultExperiment gives the defaults)")
    add_simulation_flags(p)
    p.add_argument("--relative-tolerance", type=float, default=None, metavar="RTOL",
                   help="MODEL.fmu only: CVode's relative tolerance (Model Exchange), the "
                   "tolerance of fmi2SetupExperiment (Co-Simulation; default the "
                   "DefaultExperiment's)")
    p.add_argument("--output-variables", action="append", default=None, metavar="V[,V...]",
                   help="MODEL.fmu only: the variables to record (default every output)")
    p.add_argument("--no-events", action="store_true",
                   help="record the communication points only, no rows at event instants "
                        "(a Model Exchange FMU's events, steps cut at input events)")
    p.add_argument("--check", action="store_true", help="only run the pre-flight check")
    p.add_argument("--out", metavar="DIR", help="output directory (required unless --check)")
    add_force_flag(p)
    p.set_defaults(handler=main)
    return p


def main(args):
    from ..engine.single import is_fmu_path

    verb = _simulate_one_fmu if is_fmu_path(args.system) else _simulate_system
    code = watched(args, "simulate", OUTPUT_FILES)
    if code is not None:
        return code
    return verb(args)


# what simulate writes into --out besides run.json (removed when a run host dies)
OUTPUT_FILES = ("timeseries.csv", "timeseries.parquet", "timeseries.partial.csv", "FAILED")


def _write(sim, out, force=False, save_partial=False):
    """``DIR/timeseries.csv`` (of a complete run; of a failed one with ``save_partial``
    ``DIR/timeseries.partial.csv``) and ``DIR/run.json``, in the folder claimed for
    ``simulate`` (``orchestrator.engine.outdir``: checked only now, so that a bad flag
    leaves no folder); raises the run's error after writing them."""
    with outdir.claim(out, "simulate", force=force):
        return _write_claimed(sim, out, save_partial)


def _write_claimed(sim, out, save_partial=False):
    import json
    from pathlib import Path

    from ..engine.recording import PARTIAL_NAME, write_csv, write_timeseries

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for stale in OUTPUT_FILES:  # an earlier run's files are not this run's
        (out / stale).unlink(missing_ok=True)
    files = write_timeseries(sim.timeseries, out) if sim.complete else []
    if not sim.complete and save_partial:
        df = sim.timeseries
        write_csv(out / PARTIAL_NAME, [str(c) for c in df.columns], df.to_numpy(dtype=float))
        files.append(PARTIAL_NAME)
    record = {"status": "ok" if sim.complete else str(sim.error), "complete": sim.complete,
              "rows": len(sim.timeseries), "config": sim.config, "fmus": sim.fmus,
              "preflight": sim.preflight, "units": dict(sim.timeseries.attrs.get("units", {})),
              "elapsed_s": sim.elapsed_s, "files": files + ["run.json"]}
    (out / "run.json").write_text(json.dumps(record, indent=2, default=str) + "\n")
    if sim.error is not None:
        raise sim.error
    print(f"ok: {len(sim.timeseries)} rows -> {out}")
    return 0


def _simulate_system(args):
    from ..engine.errors import ConfigError
    from ..engine.inputs import system_inputs
    from ..engine.integration import parse_integration
    from ..engine.simulate import (
        bind_parameters,
        check_system,
        experiment_times,
        load_system,
        parse_assignments,
        parse_fmu_overrides,
        parse_record,
        simulate,
    )

    common = {"fmus": parse_fmu_overrides(args.fmu), "params": parse_assignments(args.param,
                                                                                 "--param"),
              "algorithm": args.algorithm, "step": args.step, "start_time": args.start_time,
              "stop_time": args.stop_time,
              "integration": parse_integration(args.interface, args.solver, args.solver_option)}
    if args.check:
        sys_ = load_system(args.system, common["fmus"])
        user = bind_parameters(sys_, common["params"])
        h, t0, t1 = experiment_times(sys_, args.step, args.start_time, args.stop_time)
        report = check_system(sys_, h, t0, t1, args.algorithm, user, common["integration"])
        print(report.table())
        report.raise_for_errors()
        system_inputs(args.input_file, sys_, report.models)  # its columns
        return 0
    if args.out is None:
        raise ConfigError("phri-cosim simulate needs --out DIR (or --check)")
    if args.relative_tolerance is not None or args.output_variables:
        raise ConfigError("--relative-tolerance and --output-variables are the flags of one "
                          "FMU (simulate MODEL.fmu); for a system give --solver-option rtol=... "
                          "and --record COMPONENT.VARIABLE")
    sim = simulate(args.system, record=parse_record(args.record),
                   output_interval=args.output_interval, input_file=args.input_file,
                   record_events=not args.no_events, **common)
    return _write(sim, args.out, args.force, args.save_partial)


def _simulate_one_fmu(args):
    """``phri-cosim simulate MODEL.fmu`` (the flags of ``fmpy simulate``)."""
    from ..engine.errors import ConfigError
    from ..engine.integration import parse_integration
    from ..engine.simulate import parse_record, parse_value
    from ..engine.single import simulate_fmu

    if args.fmu:
        raise ConfigError("--fmu replaces a component of a system; simulate MODEL.fmu runs "
                          "that FMU: drop --fmu")
    if args.check:
        raise ConfigError("--check is the pre-flight check of a system; simulate MODEL.fmu "
                          "checks the FMU before it runs it: drop --check")
    if args.out is None:
        raise ConfigError("phri-cosim simulate MODEL.fmu needs --out DIR")
    params = {}
    for item in args.param or ():
        name, sep, text = item.partition("=")
        if not sep or not name.strip():
            raise ConfigError(f"--param {item!r} must look like VARIABLE=VALUE")
        params[name.strip()] = parse_value(text)
    interface = None
    for item in args.interface or ():
        interface = item.partition("=")[2] or item  # "ME" or "NAME=ME"
    options = {}
    for item in args.solver_option or ():
        key, _, text = item.partition("=")
        options[key.strip()] = text
    if options:
        parse_integration((), args.solver, args.solver_option)  # checks the options
    output = parse_record((args.output_variables or []) + (args.record or []))
    rtol = args.relative_tolerance
    if "rtol" in options:
        rtol = float(options["rtol"]) if rtol is None else rtol
    sim = simulate_fmu(args.system, start_time=args.start_time, stop_time=args.stop_time,
                       step=args.step, output_interval=args.output_interval,
                       relative_tolerance=rtol, input_file=args.input_file, output=output,
                       params=params, interface=interface, solver=args.solver,
                       record_events=not args.no_events)
    return _write(sim, args.out, args.force, args.save_partial)
