"""The ``phri-cosim`` command line.

Engine verbs work on any FMI 2.0 FMU or SSP system: ``validate``, ``info``,
``simulate``. Study verbs run the table-carrying study: ``run``, ``batch``,
``report``, ``list``, ``tune``. ``build`` writes our FMUs; ``bench`` measures a checkout.
Each verb's work lives in its own module; this file parses the arguments and maps
the outcome to an exit code:

====  ==================================================================
0     success
1     a check failed (``validate``)
2     usage or configuration: a bad flag, parameter, scenario, spec, system or file
3     an FMU or a run failed, or an FMU could not be built
130   interrupted (Ctrl-C); 143: terminated (SIGTERM)
70    internal error: a bug of phri-cosim, printed with its traceback
====  ==================================================================
"""

import argparse
import logging
import signal
import sys
import traceback
from pathlib import Path

from .engine.errors import ConfigError, PhriCosimError

EXIT_CHECK_FAILED, EXIT_USAGE, EXIT_RUN_FAILED = 1, 2, 3
EXIT_INTERNAL, EXIT_INTERRUPTED, EXIT_TERMINATED = 70, 130, 143


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so that work stops as after Ctrl-C."""


def _on_sigterm(signum, frame):
    raise Terminated("terminated by SIGTERM")


def _version():
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("phri-cosim")
    except PackageNotFoundError:
        return "unknown (not installed)"


# --------------------------------------------------------------------------- verbs

def _build(args):
    from .fmukit.build import build_command
    return build_command(args)


def _validate(args):
    from .engine.validate import validate_command
    return validate_command(args)


def _info(args):
    from .engine.info import info_command
    return info_command(args)


def _simulate(args):
    from .engine.simulate import simulate_command
    return simulate_command(args)


def _run(args):
    from .study.run_command import run_command
    return run_command(args)


def _batch(args):
    from .study.batch import batch_command
    return batch_command(args)


def _report(args):
    from .study.report import report_command
    return report_command(args)


def _list(args):
    from .study.listing import list_command
    return list_command(args)


def _tune(args):
    from .study.tune import tune_command
    return tune_command(args)


def _bench(args):
    # The bench is not part of the installed package: it measures a source checkout
    # (its C harnesses live in benchmarks/ and tests/), so it is found beside this package.
    checkout = Path(__file__).resolve().parents[1]
    if not (checkout / "benchmarks" / "bench.py").is_file():
        raise ConfigError("phri-cosim bench runs from a source checkout (it needs benchmarks/ "
                          f"and tests/host_harness/ beside {checkout / 'orchestrator'}); "
                          "clone the repository and pip install -e it")
    if str(checkout) not in sys.path:
        sys.path.insert(0, str(checkout))
    from benchmarks.bench import bench_command
    return bench_command(args)


# --------------------------------------------------------------------------- arguments

def _add_simulation_flags(p):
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
    _add_integration_flags(p)


def _add_integration_flags(p):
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


def _add_run(sub):
    p = sub.add_parser("run", help="run one scenario with one controller (the table study)",
                       description="Run one scenario with one controller through the FMUs "
                                   "(or the Python cores with --in-process); writes "
                                   "DIR/timeseries.csv, DIR/metrics.csv and DIR/run.json.")
    p.add_argument("--system", metavar="SSP",
                   help="SSP archive or SSD file (default: the shipped table_transport.ssp)")
    p.add_argument("--scenario", required=True,
                   help="shipped scenario name (phri-cosim list scenarios) or TOML file")
    p.add_argument("--controller", required=True,
                   help="SIC, VIC, SIC+IFC or VIC+IFC; with --study planar the strategy: "
                        "per-axis, caster or classifier")
    p.add_argument("--seed", type=int, default=0, help="noise seed (plant.seed), default 0")
    p.add_argument("--study", choices=["1d", "planar"], default="1d",
                   help="the table along a line (default) or in the plane (docs/planar.md: "
                        "the shipped planar system, its planar scenarios and strategies)")
    _add_simulation_flags(p)
    p.add_argument("--in-process", action="store_true",
                   help="step the pure-Python cores directly (the reference runner), no FMI")
    p.add_argument("--check", action="store_true", help="only run the pre-flight check")
    p.add_argument("--export-ssp", metavar="PATH", help="write the configured system as an .ssp")
    p.add_argument("--save-partial", action="store_true",
                   help="on a failed run, keep the rows recorded before the failure as "
                        "timeseries.partial.csv")
    p.add_argument("--out", metavar="DIR",
                   help="output directory (required unless --check or --export-ssp)")
    p.set_defaults(handler=_run)


def _add_simulate(sub):
    p = sub.add_parser("simulate", help="run any SSP system of FMI 2.0 CS or ME FMUs (the engine)",
                       description="Run an SSP system of FMI 2.0 Co-Simulation or Model "
                                   "Exchange FMUs with the master: pre-flight, stepping, "
                                   "recording. Writes "
                                   "DIR/timeseries.csv and DIR/run.json.")
    p.add_argument("system", metavar="SYSTEM",
                   help=".ssp archive, .ssd file or directory, or one FMU (MODEL.fmu, like "
                        "fmpy simulate: the DefaultExperiment gives the defaults)")
    _add_simulation_flags(p)
    p.add_argument("--relative-tolerance", type=float, default=None, metavar="RTOL",
                   help="MODEL.fmu only: CVode's relative tolerance (Model Exchange)")
    p.add_argument("--output-variables", action="append", default=None, metavar="V[,V...]",
                   help="MODEL.fmu only: the variables to record (default every output)")
    p.add_argument("--check", action="store_true", help="only run the pre-flight check")
    p.add_argument("--out", metavar="DIR", help="output directory (required unless --check)")
    p.set_defaults(handler=_simulate)


def _add_batch(sub):
    p = sub.add_parser("batch", help="run a batch spec (scenarios x controllers x grid x seeds)",
                       description="Run or resume a batch: DIR/metrics.csv (one row per run), "
                                   "DIR/batch.json, DIR/metrics.units.json (docs/batch.md).")
    p.add_argument("spec", metavar="SPEC", help="batch spec TOML file, or a shipped spec name "
                                                "('default')")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (resumable)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local run hosts, or Dask workers with --dask-local (default: the "
                        "usable cores)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on the Dask cluster at ADDRESS (tcp://host:8786)")
    p.add_argument("--dask-local", action="store_true",
                   help="start a Dask LocalCluster of --workers worker processes")
    p.add_argument("--retry-failed", action="store_true",
                   help="run again the runs recorded as failed")
    p.add_argument("--run-timeout", type=float, default=None, metavar="S",
                   help="seconds a run may take before its host is killed (default: none)")
    p.add_argument("--save-timeseries", action="store_true",
                   help="keep every run's time series in DIR/timeseries/RUN_ID.EXT")
    p.add_argument("--format", choices=["parquet", "csv"], default="parquet",
                   help="format of the saved time series (default parquet)")
    p.add_argument("--fmu", action="append", default=[], metavar="ROLE=PATH",
                   help="replace a component's FMU for the whole batch (repeatable); also "
                        "the spec's [fmus] table")
    p.add_argument("--in-process", action="store_true",
                   help="step the Python cores directly instead of the FMUs")
    p.add_argument("--runner", metavar="MODULE:FUNCTION",
                   help="a plug-in run function taking a RunConfig and returning the time "
                        "series (docs/batch.md), importable by the run hosts")
    p.add_argument("--quiet", action="store_true", help="no progress bar or progress lines")
    _add_integration_flags(p)  # replace the spec's [integration] table when given
    p.set_defaults(handler=_batch)


def make_parser():
    parser = argparse.ArgumentParser(
        prog="phri-cosim",
        description="Haptic pHRI controller and table-plus-human plant as FMI 2.0 CS FMUs, "
                    "with a co-simulation master, batch runs and reports.",
        epilog="exit codes: 0 ok, 1 a check failed, 2 usage or configuration, 3 an FMU or "
               "run failed, 130/143 interrupted, 70 internal error")
    parser.add_argument("--version", action="version", version=f"phri-cosim {_version()}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    sub = parser.add_subparsers(dest="verb", required=True, metavar="VERB")

    p = sub.add_parser("build", help="build the FMUs into fmus/")
    p.add_argument("--out", default="fmus", metavar="DIR", help="output directory (default fmus)")
    p.set_defaults(handler=_build)

    p = sub.add_parser("validate", help="check FMI 2.0 FMUs and SSP systems (.ssp, .ssd); "
                                        "exit 1 when a check fails")
    p.add_argument("fmus", nargs="*", metavar="FMU|SYSTEM",
                   help="the FMU files or SSP systems to check")
    p.add_argument("--format", choices=["table", "json", "junit"], default="table",
                   help="output format (default table; junit for CI)")
    p.add_argument("--check", action="append", metavar="NAME",
                   help="run only this check (repeatable): fmpy-validate, fmutool-check, "
                        "runtime-smoke, fmi2-rules")
    p.add_argument("--rules", action="store_true",
                   help="list the static FMI 2.0 rules of the fmi2-rules check and exit")
    p.set_defaults(handler=_validate)

    p = sub.add_parser("info", help="describe an FMU or an SSP system")
    p.add_argument("paths", nargs="+", metavar="FMU|SSP", help=".fmu, .ssp or .ssd files")
    p.add_argument("--format", choices=["text", "json"], default="text",
                   help="output format (default text)")
    p.set_defaults(handler=_info)

    _add_simulate(sub)
    _add_run(sub)
    _add_batch(sub)

    p = sub.add_parser("report", help="figures and an index page from a batch directory")
    p.add_argument("dir", metavar="DIR", help="a batch output directory")
    p.add_argument("--out", required=True, metavar="DIR", help="where the report goes")
    p.set_defaults(handler=_report)

    p = sub.add_parser("list", help="list the shipped scenarios, controllers or parameters")
    p.add_argument("topic", choices=["scenarios", "controllers", "parameters"],
                   help="what to list")
    p.set_defaults(handler=_list)

    p = sub.add_parser("tune", help="search the controller's free parameters for the claims",
                       description="The tuning study (docs/claims.md): an Optuna search over "
                                   "the parameters the thesis leaves open, every trial a "
                                   "resumable batch; DIR/trials.csv, held-out check, figures.")
    p.add_argument("spec", metavar="SPEC", help="tuning spec TOML file")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (resumable)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local run hosts, or Dask workers with --dask-local")
    p.add_argument("--dask-local", action="store_true",
                   help="run the trials' batches on a Dask LocalCluster")
    p.set_defaults(handler=_tune)

    p = sub.add_parser("bench", help="benchmarks: per-step cost, latency, batch throughput")
    p.add_argument("--json", metavar="PATH", help="also write every figure to PATH")
    p.add_argument("--quick", action="store_true",
                   help="a smaller run of the same measurements (well under a minute)")
    p.add_argument("--fmus", metavar="DIR",
                   help="measure the FMUs built in DIR (default: build the working tree's "
                        "into a temporary directory)")
    p.add_argument("--ten-thousand", action="store_true",
                   help="run the whole 10,000-run batch instead of extrapolating (minutes)")
    p.set_defaults(handler=_bench)
    return parser


def main(argv=None):
    args = make_parser().parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        return args.handler(args) or 0
    except ConfigError as exc:
        return _fail(args, exc, EXIT_USAGE)
    except PhriCosimError as exc:  # FMUError, BuildError: an FMU or a run failed
        return _fail(args, exc, EXIT_RUN_FAILED)
    except OSError as exc:  # a file that cannot be read or written: say which, no traceback
        return _fail(args, exc, EXIT_USAGE)
    except Terminated:
        print(f"phri-cosim {args.verb}: terminated", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print(f"phri-cosim {args.verb}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception:
        traceback.print_exc()
        print(f"phri-cosim {args.verb}: internal error (a bug of phri-cosim, please report it "
              "with the traceback above)", file=sys.stderr)
        return EXIT_INTERNAL
    finally:
        signal.signal(signal.SIGTERM, previous)


def _fail(args, exc, code):
    print(f"phri-cosim {args.verb}: error: {getattr(exc, 'cli_message', None) or exc}",
          file=sys.stderr)
    return code


if __name__ == "__main__":
    sys.exit(main())
