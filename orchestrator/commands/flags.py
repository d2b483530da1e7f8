"""The flag groups several verbs share: one place for each flag's name, default and help."""


def add_simulation_flags(p):
    """Flags shared by ``run`` and ``simulate``."""
    p.add_argument("--param", action="append", default=[], metavar="C.V=VALUE",
                   help="set a parameter, e.g. controller.b0=15 (repeatable)")
    p.add_argument("--fmu", action="append", default=[], metavar="ROLE=PATH",
                   help="replace a component's FMU, e.g. plant=my_plant.fmu (repeatable)")
    p.add_argument("--algorithm", choices=["gauss-seidel", "jacobi"], default="gauss-seidel",
                   help="master algorithm (default gauss-seidel; docs/master.md)")
    p.add_argument("--step", type=float, default=None, metavar="H",
                   help="communication step h in s (default: the system's, 0.01 s for ours)")
    p.add_argument("--start-time", type=float, default=None, metavar="T0",
                   help="start time in s (default: the system's DefaultExperiment, else 0)")
    p.add_argument("--stop-time", type=float, default=None, metavar="T1",
                   help="stop time in s (default: the scenario's end, else the system's)")
    p.add_argument("--record", action="append", default=None, metavar="C.V[,C.V...]",
                   help="record only these variables (repeatable or comma-separated; "
                        "default: every numeric output)")
    p.add_argument("--output-interval", type=float, default=None, metavar="S",
                   help="keep one row every S seconds, a multiple of the step (default: "
                        "every communication point; for one FMU a finer one is its step)")
    p.add_argument("--input-file", default=None, metavar="CSV",
                   help="inputs from a CSV: time, then one column per input (COMPONENT.INPUT, "
                        "or a bare name unique among the unconnected inputs); continuous Real "
                        "inputs linear, the others held, a repeated time a jump (docs/master.md)")
    p.add_argument("--run-timeout", type=float, default=None, metavar="S",
                   help="seconds the run may take: its run host is killed past S (an FMU "
                        "error, exit 3, like a crashing FMU; docs/security.md)")
    p.add_argument("--save-partial", action="store_true",
                   help="on a failed run (also a crashed or timed-out one), keep the rows "
                        "recorded before the failure as timeseries.partial.csv")
    add_integration_flags(p)


def watched(args, verb, stale):
    """The verb's exit code from its run host (``orchestrator.engine.watchdog``: a child
    forked to do the work, so that a crashing or hanging FMU is an FMU error with its
    run.json), or None when this process does the work: in the run host itself, for a
    run that writes no ``--out`` (``--check``, ``--export-ssp`` alone), for
    ``--in-process`` without ``--run-timeout`` (no FMU code), and where no run host can be
    forked (Windows, ``PHRI_COSIM_FORK=0``, a thread other than the main one)."""
    from ..engine import watchdog
    from ..engine.errors import ConfigError

    if watchdog.in_host():
        return None
    watchdog.check_timeout(args.run_timeout)
    timeout = args.run_timeout
    if args.out is None or args.check:
        if timeout is not None:
            raise ConfigError("--run-timeout limits a run that writes --out DIR; it does not "
                              "apply to --check or to --export-ssp alone")
        return None
    if getattr(args, "in_process", False) and timeout is None:
        return None
    if not watchdog.can_fork():
        if timeout is not None:
            raise ConfigError(f"--run-timeout needs a run host forked from this process, "
                              f"which this system, {watchdog.FORK_ENV}=0 or a thread other "
                              "than the main one does not allow; drop --run-timeout")
        return None
    what = ", ".join(args.fmu) or getattr(args, "system", None) or "the shipped system's"
    return watchdog.host(watchdog.Watch(out=args.out, verb=verb, what=what, stale=stale,
                                        timeout=timeout, save_partial=args.save_partial,
                                        force=args.force))


def add_force_flag(p):
    """``--force`` of every verb that writes a folder (``orchestrator.engine.outdir``)."""
    p.add_argument("--force", action="store_true",
                   help="write into an --out folder that holds another verb's results (a "
                        "folder another verb is writing is always refused)")


def add_integration_flags(p):
    """The FMI interface and Model Exchange solver flags of ``run``, ``simulate``, ``batch``."""
    p.add_argument("--interface", action="append", default=[], metavar="COMPONENT=CS|ME",
                   help="run COMPONENT through its FMU's Co-Simulation (CS or CoSimulation) or "
                        "Model Exchange (ME or ModelExchange) interface (repeatable; default "
                        "CS when the FMU has it, else ME)")
    p.add_argument("--solver", default=None, metavar="{CVode,RK4}",
                   help="solver of the Model Exchange components (default CVode)")
    p.add_argument("--solver-option", action="append", default=[], metavar="KEY=VALUE",
                   help="a solver option, repeatable: rtol (CVode, default 1e-6), max_step "
                        "(CVode, s, default the step), rk4_step (RK4, s, default step/10)")
