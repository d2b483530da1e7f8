"""Validation of FMI 2.0 FMUs and SSP systems: four independent checks on any FMU.

1. ``fmpy-validate``: fmpy's validation of modelDescription.xml (XML schema,
   names, start values, causality/variability/initial, units, ModelStructure).
2. ``fmutool-check``: ``fmutool -input FMU -check`` (PyPI fmu-manipulation-toolbox),
   a second checker (XSD and the FMI rules the schema cannot express).
3. ``runtime-smoke``: instantiate, set up and initialise, 10 steps of the
   DefaultExperiment step size with finite outputs, reset, re-initialise and the
   same 10 steps with bit-identical outputs ("outputs differ after fmi2Reset"
   otherwise), get/set (and serialise) the FMU state with bit-identical re-steps
   when the FMU says it can, terminate, free. The modelDescription.xml is read
   without fmpy's validating reader: its defects are the other checks' to report.
   It runs in a child process, so an
   FMU that crashes its host fails the check instead of killing the validator.
   A Model Exchange interface (alone or beside Co-Simulation) is simulated for 10
   output intervals with fmpy.
4. ``fmi2-rules``: our static FMI 2.0 rules (``fmi2_rules`` in this package), each failure
   naming the variable, the rule id, the spec section and the fix. FMI 3.0 and
   Model Exchange-only FMUs are reported as not checked (SKIP), not as a pass.
   ``--rules`` lists the rules.

An ``.ssp`` or ``.ssd`` (or a directory holding SystemStructure.ssd) is checked as a
system instead: schema, archive, every FMU, connections, bindings
(the module ``system``).

Output: a table (default), ``--format json`` or ``--format junit`` (one testsuite
per FMU, one testcase per check; a failed ``fmi2-rules`` carries the rule ids).
``--check NAME`` runs only the named checks. Exit code 0 when every check passes
(or is skipped), 1 otherwise.

One module per check family: ``fmpy_validate``, ``fmutool_check``, ``runtime_smoke``
(also the child process the check starts), ``fmi2_rules`` (the rule engine, with the model
of ``fmi2_model``, the helpers of ``fmi2_rulebase`` and the rules of
``fmi2_rules_variables`` and ``fmi2_rules_structure``) and ``system`` (an SSP system).
``result`` holds :class:`CheckResult`, ``screen`` the archive screen every check runs
behind, ``fmu_checks`` the list of checks and :func:`validate_fmu`, ``reports`` the
table, JSON and JUnit output. ``phri-cosim validate`` (``orchestrator/commands/validate.py``)
is the command line.
"""

from .fmu_checks import CHECKS, validate_fmu
from .reports import FORMATS, format_json, format_junit, format_table
from .result import CheckResult
from .system import is_system, validate_system

__all__ = ["CHECKS", "FORMATS", "CheckResult", "format_json", "format_junit", "format_table",
           "is_system", "validate_fmu", "validate_system"]
