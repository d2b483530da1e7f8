"""``phri-cosim bench``: the benchmarks of a source checkout (docs/performance.md).

The bench is not part of the installed package: it measures a source checkout, and its
C harnesses live in the checkout's ``benchmarks/`` and ``tests/``. :func:`load_bench`
imports the ``benchmarks`` package of the checkout this ``orchestrator`` package runs
from -- the directory beside it, as a ``pip install -e`` clone has it -- by file location
(``importlib.util.spec_from_file_location``, the "importing a source file directly" recipe
of the importlib documentation), so ``sys.path`` is left alone; a ``benchmarks`` package
already imported (``python -m benchmarks.bench``) is used as it is. The flags are declared
here once: ``python -m benchmarks.bench`` parses its arguments with this :func:`add_parser`.
"""

import importlib
import importlib.util
import sys
from pathlib import Path

from ..engine.errors import ConfigError

CHECKOUT = Path(__file__).resolve().parents[2]  # the directory holding orchestrator/


def add_parser(subparsers):
    p = subparsers.add_parser(
        "bench", help="benchmarks: per-step cost, latency, batch throughput",
        description="Measure a source checkout (docs/performance.md): the per-step cost of "
                    "the closed loop against the in-process floor, libcosim and Ecos, FMU "
                    "latency, batch throughput and memory. Prints the figures; --json also "
                    "writes them. A full run takes minutes, --quick well under one.")
    p.add_argument("--json", metavar="PATH", help="also write every figure to PATH")
    p.add_argument("--quick", action="store_true",
                   help="a smaller run of the same measurements (well under a minute)")
    p.add_argument("--fmus", metavar="DIR",
                   help="measure the FMUs built in DIR (default: build the working tree's "
                        "into a temporary directory)")
    p.add_argument("--ten-thousand", action="store_true",
                   help="run the whole 10,000-run batch instead of extrapolating (minutes)")
    p.add_argument("--section", action="append", default=None, metavar="NAME",
                   help="run only this section (repeatable): step_cost, latency, batch, "
                        "master_notes, end_to_end, host_setup, instantiate (default: all)")
    p.set_defaults(handler=main)
    return p


def load_bench(checkout=None):
    """The module ``benchmarks.bench`` of the source checkout ``checkout``; a ConfigError
    naming the fix when ``checkout`` is not one (an installed, non-editable package).
    Default: :data:`CHECKOUT`, the directory holding this ``orchestrator`` package."""
    checkout = Path(CHECKOUT if checkout is None else checkout)
    package = checkout / "benchmarks"
    if not (package / "bench.py").is_file() or not (package / "__init__.py").is_file():
        raise ConfigError("phri-cosim bench runs from a source checkout (it needs benchmarks/ "
                          f"and tests/host_harness/ beside {checkout / 'orchestrator'}); "
                          "clone the repository and pip install -e it")
    if "benchmarks" not in sys.modules:
        spec = importlib.util.spec_from_file_location(
            "benchmarks", package / "__init__.py", submodule_search_locations=[str(package)])
        module = importlib.util.module_from_spec(spec)
        sys.modules["benchmarks"] = module
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules["benchmarks"]
            raise
    return importlib.import_module("benchmarks.bench")


def main(args):
    return load_bench().bench_command(args)
