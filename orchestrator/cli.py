"""The ``phri-cosim`` command line.

Engine verbs work on any FMI 2.0 FMU or SSP system: ``validate``, ``info``,
``simulate``. Study verbs run the table-carrying study: ``run``, ``batch``,
``report``, ``list``, ``tune``. ``build`` writes our FMUs; ``bench`` measures a checkout.
Each verb is one module of ``orchestrator/commands/`` (its flags and its ``main``), the
work itself lives in the library; this file assembles the verbs, sets up logging and
signals, and maps the outcome to an exit code:

====  ==================================================================
0     success
1     a check failed (``validate``)
2     usage or configuration: a bad flag, parameter, scenario, spec, system or file, also
      an FMU file refused before any of its code runs (not a readable or safe archive, no
      binary for this platform, not fitting the system)
3     an FMU or a run failed (its code ran: its library did not load, an FMI call failed,
      it crashed or passed --run-timeout), or an FMU could not be built
130   interrupted (Ctrl-C); 143: terminated (SIGTERM)
70    internal error: a bug of phri-cosim, printed with its traceback
====  ==================================================================
"""

import _signal  # signal's own module: see engine/interrupts.py
import argparse
import gc
import importlib
import os
import sys

from .engine import lazylog, watchdog
from .engine.errors import ConfigError, PhriCosimError

EXIT_CHECK_FAILED, EXIT_USAGE, EXIT_RUN_FAILED = 1, 2, 3
EXIT_INTERNAL, EXIT_INTERRUPTED, EXIT_TERMINATED = 70, 130, 143
YOUNG_OBJECTS = 10_000  # allocations between two collections of young objects (Python: 700)


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so that work stops as after Ctrl-C."""


def _on_sigterm(signum, frame):
    raise Terminated("terminated by SIGTERM")


def _version():
    from .study.record import dist_version

    return dist_version("phri-cosim") or "unknown (not installed)"


class _VersionAction(argparse.Action):
    """``--version``: the installed version, looked up only when asked for (a run does
    not pay for it)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS,
                 help="show program's version number and exit"):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        parser._print_message(f"phri-cosim {_version()}\n", sys.stdout)
        parser.exit()


def _terminal_columns():
    """The terminal's width as ``shutil.get_terminal_size().columns`` gives it: $COLUMNS,
    else standard output's terminal, else 80."""
    try:
        columns = int(os.environ["COLUMNS"])
    except (KeyError, ValueError):
        columns = 0
    if columns <= 0:
        try:
            columns = os.get_terminal_size(sys.__stdout__.fileno()).columns or 80
        except (AttributeError, ValueError, OSError):
            columns = 80
    return columns


class _Parser(argparse.ArgumentParser):
    """argparse's parser, its help formatted to the width argparse would choose, found
    without ``shutil``: argparse imports it (with ``bz2`` and ``lzma``) to check every
    flag it adds. The width is found once per parser, when it is made, not at each of
    the formatters argparse makes (one per flag added). The verbs' sub-parsers are of
    this class too."""

    def __init__(self, *args, **kwargs):
        self._width = _terminal_columns() - 2  # before argparse adds -h (a formatter)
        super().__init__(*args, **kwargs)

    def _get_formatter(self):
        return self.formatter_class(prog=self.prog, width=self._width)


# one module of orchestrator.commands per verb, in the order of ``phri-cosim --help``
VERBS = ("build", "validate", "info", "simulate", "run", "batch", "report", "list", "tune",
         "bench")


def _chosen_verb(argv):
    """The verb ``argv`` names before any other option, or None (then every verb's parser
    is built: ``phri-cosim --help`` lists them, a misspelt verb is named among them)."""
    for arg in argv:
        if arg in ("-v", "--verbose"):
            continue
        return arg if arg in VERBS else None
    return None


def make_parser(verbs=VERBS):
    """The ``phri-cosim`` parser with the sub-parsers of ``verbs`` (default: all)."""
    parser = _Parser(
        prog="phri-cosim",
        description="Haptic pHRI controller and table-plus-human plant as FMI 2.0 CS FMUs, "
                    "with a co-simulation master, batch runs and reports.",
        epilog="exit codes: 0 ok, 1 a check failed, 2 usage or configuration, 3 an FMU or "
               "run failed, 130/143 interrupted, 70 internal error")
    parser.add_argument("--version", action=_VersionAction)
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    sub = parser.add_subparsers(dest="verb", required=True, metavar="VERB")
    for verb in verbs:
        importlib.import_module(f".commands.{verb}", __package__).add_parser(sub)
    return parser


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    verb = _chosen_verb(argv)  # only its parser: a run does not build (import) the others'
    args = make_parser(VERBS if verb is None else (verb,)).parse_args(argv)
    args.argv = argv  # for a watched run host
    lazylog.set_up(lazylog.DEBUG if args.verbose else lazylog.WARNING,
                   "%(levelname)s %(name)s: %(message)s")
    previous = _signal.signal(_signal.SIGTERM, _on_sigterm)
    code = EXIT_INTERNAL
    try:
        code = _outcome(args)
        return code
    finally:
        _signal.signal(_signal.SIGTERM, previous)
        watchdog.exit_if_host(code)  # a forked run host ends here, its work done


def run_cli():
    """The program ``phri-cosim`` (its console script, ``python -m orchestrator.cli``):
    :func:`as_program`, :func:`main`, and then the process ends without the
    interpreter's finalization, which takes longer than the rest of a short run's ending
    (freeing every module and object one by one, about 20 ms here): the output streams
    are flushed and the ``atexit`` functions run (logging's flush, the removal of
    extractions outside the extraction cache), as at a normal exit, then ``os._exit``.
    Only when no other thread runs; else, and for a ``SystemExit`` (usage errors,
    ``--help``), the normal exit. :func:`main` itself returns, for callers in a process
    that goes on."""
    as_program()
    code = main()
    threading = sys.modules.get("threading")
    if threading is not None and threading.active_count() > 1:
        sys.exit(code)
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:  # noqa: BLE001 - a closed or broken stream: as a normal exit
            sys.exit(code)
    import atexit

    atexit._run_exitfuncs()  # what the interpreter runs at exit (threads are checked above)
    os._exit(code if isinstance(code, int) and 0 <= code < 256 else EXIT_INTERNAL)


def as_program():
    """What the program ``phri-cosim`` sets in its own process before :func:`main` (which
    changes neither, for callers in a process of their own):

    - its garbage collection, for a program whose objects are mostly its modules': those
      imported so far are left out of collections (``gc.freeze``), and young objects are
      collected after ``YOUNG_OBJECTS`` allocations instead of 700. A run's imports made
      the collector walk the same long-lived objects some twenty times, about 5 ms of a
      native run, and find no garbage; cyclic garbage is still collected;
    - argparse's own strings (``usage:``, ``options``, the help of ``-h``) used as
      written, not looked up through ``gettext`` (``argparse._``): each parser made looked
      up each of them, which imports ``locale`` and tests for a catalog file per string,
      about 1.5 ms of a run. phri-cosim's messages are English, and no catalog
      translates argparse's (Python ships none)."""
    gc.freeze()
    gc.set_threshold(YOUNG_OBJECTS, *gc.get_threshold()[1:])
    argparse._ = str


def _outcome(args):
    """The verb's exit code: its own, or the one of the error it raised (the table in
    this module's docstring)."""
    try:
        return args.handler(args) or 0
    except ConfigError as exc:
        return _fail(args, exc, EXIT_USAGE)
    except PhriCosimError as exc:  # FMUError, BuildError: an FMU or a run failed
        return _fail(args, exc, EXIT_RUN_FAILED)
    except OSError as exc:  # a file that cannot be read or written: say which, no traceback
        return _fail(args, exc, EXIT_USAGE)
    except KeyboardInterrupt as exc:
        if not (isinstance(exc, Terminated) or getattr(exc, "signum", None) == _signal.SIGTERM):
            print(f"phri-cosim {args.verb}: interrupted", file=sys.stderr)
            return EXIT_INTERRUPTED
        print(f"phri-cosim {args.verb}: terminated", file=sys.stderr)
        return EXIT_TERMINATED
    except Exception:
        import traceback  # only for a bug's report

        traceback.print_exc()
        print(f"phri-cosim {args.verb}: internal error (a bug of phri-cosim, please report it "
              "with the traceback above)", file=sys.stderr)
        return EXIT_INTERNAL


def _fail(args, exc, code):
    print(f"phri-cosim {args.verb}: error: {getattr(exc, 'cli_message', None) or exc}",
          file=sys.stderr)
    return code


if __name__ == "__main__":
    run_cli()
