"""phri-cosim's orchestrator: a co-simulation master for FMI 2.0 FMUs and the table study.

What is public, and where it lives (everything else is internal and may change):

==========================  ============================================================
``simulate(system, ...)``   run any SSP system of FMI 2.0 CS/ME FMUs (the engine:
                            ``orchestrator.engine.simulate``); returns a ``Simulation``
``read_system(path)``       read an ``.ssp``/``.ssd`` into a ``System``
                            (``orchestrator.engine.ssp``)
``validate_fmu(path)``      the compliance checks of ``phri-cosim validate`` on one FMU
``run(scenario, ...)``      one run of the table study (``orchestrator.study.api``);
                            returns a ``RunResult`` (time series, metrics, run record)
``run_batch(spec, out)``    a resumable batch of runs (``orchestrator.study.batch``)
``write_report(dir, out)``  the figures and claims of a batch directory
errors                      ``PhriCosimError`` and its subclasses ``ConfigError`` (bad
                            input), ``SystemDescriptionError``, ``PreflightError``,
                            ``FMUError`` (an FMU or a run failed)
==========================  ============================================================

The command line (``phri-cosim``, ``orchestrator.cli``) is built on the same functions.
The package's three wings, their rules and why: ``docs/architecture.md``.
"""

from .engine.errors import (
    ConfigError,
    FMUError,
    PhriCosimError,
    PreflightError,
    SystemDescriptionError,
)

# name -> (module, attribute): imported on first use, so `import orchestrator` stays light
_LAZY = {
    "simulate": ("orchestrator.engine.simulate", "simulate"),
    "Simulation": ("orchestrator.engine.simulate", "Simulation"),
    "read_system": ("orchestrator.engine.ssp", "read_system"),
    "validate_fmu": ("orchestrator.engine.validate", "validate_fmu"),
    "run": ("orchestrator.study.api", "run"),
    "RunResult": ("orchestrator.study.api", "RunResult"),
    "run_batch": ("orchestrator.study.batch", "run_batch"),
    "write_report": ("orchestrator.study.report", "write_report"),
}

__all__ = ["ConfigError", "FMUError", "PhriCosimError", "PreflightError",
           "SystemDescriptionError", *_LAZY]


def __getattr__(name):
    if name in _LAZY:
        import importlib

        module, attribute = _LAZY[name]
        return getattr(importlib.import_module(module), attribute)
    raise AttributeError(f"module 'orchestrator' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
