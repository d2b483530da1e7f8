"""``phri-cosim simulate SYSTEM``: any SSP system of FMI 2.0 CS or ME FMUs, end to end
(``orchestrator.engine.simulate``); writes DIR/timeseries.csv and DIR/run.json."""

from .flags import add_simulation_flags


def add_parser(subparsers):
    p = subparsers.add_parser("simulate",
                              help="run any SSP system of FMI 2.0 CS or ME FMUs (the engine)",
                              description="Run an SSP system of FMI 2.0 Co-Simulation or Model "
                                          "Exchange FMUs with the master: pre-flight, stepping, "
                                          "recording. Writes "
                                          "DIR/timeseries.csv and DIR/run.json.")
    p.add_argument("system", metavar="SYSTEM", help=".ssp archive, .ssd file or directory")
    add_simulation_flags(p)
    p.add_argument("--check", action="store_true", help="only run the pre-flight check")
    p.add_argument("--out", metavar="DIR", help="output directory (required unless --check)")
    p.set_defaults(handler=main)
    return p


def main(args):
    import json
    from pathlib import Path

    from ..engine.errors import ConfigError
    from ..engine.integration import parse_integration
    from ..engine.recording import write_timeseries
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
        return 0
    if args.out is None:
        raise ConfigError("phri-cosim simulate needs --out DIR (or --check)")
    sim = simulate(args.system, record=parse_record(args.record),
                   output_interval=args.output_interval, **common)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    files = write_timeseries(sim.timeseries, out) if sim.complete else []
    record = {"status": "ok" if sim.complete else str(sim.error), "complete": sim.complete,
              "rows": len(sim.timeseries), "config": sim.config, "fmus": sim.fmus,
              "preflight": sim.preflight, "units": dict(sim.timeseries.attrs.get("units", {})),
              "elapsed_s": sim.elapsed_s, "files": files + ["run.json"]}
    (out / "run.json").write_text(json.dumps(record, indent=2, default=str) + "\n")
    if sim.error is not None:
        raise sim.error
    print(f"ok: {len(sim.timeseries)} rows -> {out}")
    return 0
