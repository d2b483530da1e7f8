"""What each FMI 2.0 rule says when it fails: every finding of every failing case of
tests/test_fmi2_rule_edges.py (``EDGES``: the boundary cases and the other branches of
each rule), its rule, subject and message, in rule order.

The messages are what a user reads in ``validate``'s output: a rule that flags the right
variable but says the wrong thing (the wrong bound, the wrong index, the wrong list, a
count off by one) fails here. The expected findings are written out in ``SAYS``, one
entry per failing case; ``SAYS_TOGETHER`` holds the defects that break more than one rule.
"""

import fmi2_corpus
import pytest
from test_fmi2_rule_edges import (
    BINARY,
    CS_FUNCTIONS,
    EDGES,
    SOURCES,
    TOGETHER,
    archive,
    exports,
    model_of,
)

from orchestrator.engine.validate import fmi2_rules

SAYS = {
    ("fmi2-guid", "a guid of blanks"): [
        ("fmi2-guid", "fmiModelDescription",
         "the guid attribute is empty"),
    ],
    ("fmi2-guid", "no guid"): [
        ("fmi2-guid", "fmiModelDescription",
         "no guid attribute"),
    ],
    ("fmi2-default-experiment", "stopTime a hair before startTime"): [
        ("fmi2-default-experiment", "DefaultExperiment/@stopTime",
         "stopTime 0.9999999999 is before startTime 1"),
    ],
    ("fmi2-default-experiment", "tolerance 0"): [
        ("fmi2-default-experiment", "DefaultExperiment/@tolerance",
         "0 is not > 0"),
    ],
    ("fmi2-default-experiment", "stepSize 0"): [
        ("fmi2-default-experiment", "DefaultExperiment/@stepSize",
         "0 is not > 0"),
    ],
    ("fmi2-default-experiment", "stopTime inf"): [
        ("fmi2-default-experiment", "DefaultExperiment/@stopTime",
         "'inf' is not a finite number"),
    ],
    ("fmi2-name-unique", "a name repeated"): [
        ("fmi2-name-unique", "g",
         "ScalarVariable 7 has the name of ScalarVariable 6"),
    ],
    ("fmi2-naming", "empty indices"): [
        ("fmi2-naming", "wheel[].angle",
         "does not parse as a structured name (2.2.9 grammar)"),
    ],
    ("fmi2-naming", "an empty part"): [
        ("fmi2-naming", "wheel..angle",
         "does not parse as a structured name (2.2.9 grammar)"),
    ],
    ("fmi2-naming", "an unknown convention"): [
        ("fmi2-naming", "fmiModelDescription/@variableNamingConvention",
         "'Structured' is neither 'flat' nor 'structured'"),
    ],
    ("fmi2-naming", "an empty name"): [
        ("fmi2-naming", "ScalarVariable 7",
         "the name is empty"),
    ],
    ("fmi2-value-reference", "one more"): [
        ("fmi2-value-reference", "e",
         "valueReference '4294967296' is not an unsigned 32-bit integer"),
    ],
    ("fmi2-value-reference", "a signed one"): [
        ("fmi2-value-reference", "e",
         "valueReference '-6' is not an unsigned 32-bit integer"),
    ],
    ("fmi2-value-reference", "none"): [
        ("fmi2-value-reference", "e",
         "no valueReference"),
    ],
    ("fmi2-causality-variability", "a discrete parameter"): [
        ("fmi2-causality-variability", "e",
         "causality=parameter with variability=discrete is not allowed: parameters are fixed or "
         "tunable by definition"),
    ],
    ("fmi2-causality-variability", "an unknown causality"): [
        ("fmi2-causality-variability", "e",
         "causality 'Parameter' is unknown"),
    ],
    ("fmi2-causality-variability", "an unknown variability"): [
        ("fmi2-causality-variability", "e",
         "variability 'Tunable' is unknown"),
    ],
    ("fmi2-continuous-real", "a continuous Integer"): [
        ("fmi2-continuous-real", "bounces",
         'a Integer variable has variability="continuous"'),
    ],
    ("fmi2-continuous-real", "an Integer without a variability (continuous by default)"): [
        ("fmi2-continuous-real", "bounces",
         'a Integer variable has variability="continuous" (no variability attribute: the '
         "schema's default is continuous)"),
    ],
    ("fmi2-independent", "a second one"): [
        ("fmi2-independent", "time, t2",
         '2 variables have causality="independent"'),
    ],
    ("fmi2-initial", "a calculatedParameter with initial=exact"): [
        ("fmi2-initial", "g2",
         "initial=exact with causality=calculatedParameter, variability=fixed: the table allows "
         "one of approx, calculated"),
    ],
    ("fmi2-initial", "an input with an initial"): [
        ("fmi2-initial", "mode",
         "initial=exact with causality=input, variability=discrete: the table allows no initial "
         "attribute at all"),
    ],
    ("fmi2-start", "initial=approx without one"): [
        ("fmi2-start", "wheel[1].angle",
         "no start value although initial=approx"),
    ],
    ("fmi2-start", "a calculated output with one"): [
        ("fmi2-start", "bounces",
         "start=0 although initial=calculated"),
    ],
    ("fmi2-start", "an input without one"): [
        ("fmi2-start", "mode",
         "no start value although causality=input"),
    ],
    ("fmi2-start", "the independent variable with one"): [
        ("fmi2-start", "time",
         "start=0 although causality=independent"),
    ],
    ("fmi2-min-max", "min a hair above max"): [
        ("fmi2-min-max", "e",
         "min=0.7000000001 is greater than max=0.7"),
    ],
    ("fmi2-min-max", "max below the declared type's min"): [
        ("fmi2-min-max", "g",
         "min=0 is greater than max=-1"),
    ],
    ("fmi2-start-range", "start a hair below min"): [
        ("fmi2-start-range", "e",
         "start=0.4999999999 is below min=0.5"),
    ],
    ("fmi2-start-range", "start a hair above max"): [
        ("fmi2-start-range", "e",
         "start=1.0000000001 is above max=1"),
    ],
    ("fmi2-start-range", "start below the declared type's min"): [
        ("fmi2-start-range", "g",
         "start=-1e-9 is below min=0"),
    ],
    ("fmi2-nominal", "nominal -0"): [
        ("fmi2-nominal", "e",
         "nominal=-0.0 is not a positive number"),
    ],
    ("fmi2-nominal", "nominal inf"): [
        ("fmi2-nominal", "e",
         "nominal=inf is not a positive number"),
    ],
    ("fmi2-nominal", "a type's nominal 0"): [
        ("fmi2-nominal", "g",
         "nominal=0 is not a positive number"),
        ("fmi2-nominal", "g2",
         "nominal=0 is not a positive number"),
        ("fmi2-nominal", "type Acceleration",
         "nominal=0 is not positive"),
    ],
    ("fmi2-unit", "the unit in another case"): [
        ("fmi2-unit", "e",
         "unit 'S' is not defined in UnitDefinitions"),
    ],
    ("fmi2-unit", "a type's unit undefined"): [
        ("fmi2-unit", "type Acceleration",
         "unit 'm/s3' is not defined in UnitDefinitions"),
    ],
    ("fmi2-unit", "an undefined unit with a display unit (no display-unit finding)"): [
        ("fmi2-unit", "e",
         "unit 'S' is not defined in UnitDefinitions"),
    ],
    ("fmi2-display-unit", "the display unit in another case"): [
        ("fmi2-display-unit", "body.h",
         "displayUnit 'MM' is not a DisplayUnit of unit 'm'"),
    ],
    ("fmi2-display-unit", "a display unit without a unit"): [
        ("fmi2-display-unit", "e",
         "displayUnit 'mm' without a unit to convert from"),
    ],
    ("fmi2-display-unit", "a type's display unit undefined"): [
        ("fmi2-display-unit", "type Acceleration",
         "displayUnit 'mm' is not a DisplayUnit of unit 'm/s2'"),
    ],
    ("fmi2-display-unit", "a display unit not of the declared type's unit"): [
        ("fmi2-display-unit", "g",
         "displayUnit 'mm' is not a DisplayUnit of unit 'm/s2'"),
    ],
    ("fmi2-declared-type", "a Real of an Enumeration type"): [
        ("fmi2-declared-type", "e",
         "a Real variable declares type 'Mode', which is a Enumeration"),
    ],
    ("fmi2-declared-type", "an undefined type"): [
        ("fmi2-declared-type", "mode",
         "declaredType 'Modes' is not a SimpleType of TypeDefinitions"),
    ],
    ("fmi2-declared-type", "an Enumeration without one"): [
        ("fmi2-declared-type", "mode",
         "an Enumeration variable needs a declaredType"),
    ],
    ("fmi2-vr-unique", "two with a start"): [
        ("fmi2-vr-unique", "e, wheel[1].angle",
         "2 non-constant Real variables with start values share valueReference 6: aliases have "
         "one value, so at most one of them may have a start value"),
    ],
    ("fmi2-alias", "aliases of two units"): [
        ("fmi2-alias", "valueReference 1 (Real: body.h, h_out)",
         "aliases (one value) with different units (body.h: m, h_out: m/s)"),
    ],
    ("fmi2-alias", "a constant aliasing a variable"): [
        ("fmi2-alias", "valueReference 7 (Real: wheel[1].angle, c)",
         "mixes constants with variables that change"),
    ],
    ("fmi2-alias", "constant aliases of two values"): [
        ("fmi2-alias", "valueReference 20 (Real: c1, c2)",
         "constant aliases with different start values"),
    ],
    ("fmi2-alias", "String constant aliases of two values"): [
        ("fmi2-alias", "valueReference 20 (String: s1, s2)",
         "constant aliases with different start values"),
    ],
    ("fmi2-alias", "an alias of the independent variable"): [
        ("fmi2-alias", "valueReference 0 (Real: time, t_alias)",
         "the independent variable has an alias"),
    ],
    ("fmi2-outputs", "an output twice"): [
        ("fmi2-outputs", "bounces",
         "listed twice in Outputs (index 10)"),
    ],
    ("fmi2-outputs", "a parameter listed"): [
        ("fmi2-outputs", "g",
         "listed in Outputs (index 6) but causality=parameter"),
    ],
    ("fmi2-outputs", "an output missing"): [
        ("fmi2-outputs", "h_out",
         "an output (index 8) missing from Outputs"),
    ],
    ("fmi2-outputs", "an index that is no variable"): [
        ("fmi2-outputs", "Outputs/Unknown index=14",
         "index '14' is not a ScalarVariable index (1..13)"),
    ],
    ("fmi2-initial-unknowns", "two swapped"): [
        ("fmi2-initial-unknowns", "InitialUnknowns",
         "not ordered by ScalarVariable index"),
    ],
    ("fmi2-initial-unknowns", "one listed twice"): [
        ("fmi2-initial-unknowns", "g2",
         "listed twice in InitialUnknowns"),
    ],
    ("fmi2-initial-unknowns", "a calculatedParameter missing"): [
        ("fmi2-initial-unknowns", "g2",
         "missing from InitialUnknowns (index 13)"),
    ],
    ("fmi2-initial-unknowns", "a parameter listed"): [
        ("fmi2-initial-unknowns", "g",
         "listed in InitialUnknowns (index 6) but is not an initial unknown"),
    ],
    ("fmi2-initial-unknowns", "an index that is no variable"): [
        ("fmi2-initial-unknowns", "InitialUnknowns/Unknown index=14",
         "index '14' is not a ScalarVariable index"),
    ],
    ("fmi2-dependencies", "a repeated index"): [
        ("fmi2-dependencies", "bounces (Outputs)",
         "dependencies '2 9 9' are not strictly ascending"),
    ],
    ("fmi2-dependencies", "descending"): [
        ("fmi2-dependencies", "bounces (Outputs)",
         "dependencies '9 2' are not strictly ascending"),
    ],
    ("fmi2-dependencies", "one past the last index"): [
        ("fmi2-dependencies", "bounces (Outputs)",
         "dependencies 14 not ScalarVariable indices (1..13)"),
    ],
    ("fmi2-dependencies", "index 0"): [
        ("fmi2-dependencies", "bounces (Outputs)",
         "dependencies 0 not ScalarVariable indices (1..13)"),
    ],
    ("fmi2-dependencies", "itself"): [
        ("fmi2-dependencies", "bounces (Outputs)",
         "depends on itself"),
    ],
    ("fmi2-dependencies", "an output on a parameter (not a Known of Outputs)"): [
        ("fmi2-dependencies", "bounces (Outputs)",
         "depends on g (index 6, causality=parameter), which is not a Known of Outputs"),
    ],
    ("fmi2-dependencies", "an initial unknown on an approx variable"): [
        ("fmi2-dependencies", "g2 (InitialUnknowns)",
         "depends on wheel[1].angle (index 11, causality=local), which is not a Known of "
         "InitialUnknowns"),
    ],
    ("fmi2-dependencies-kind", "one kind fewer"): [
        ("fmi2-dependencies-kind", "bounces (Outputs)",
         "1 dependenciesKind for 2 dependencies"),
    ],
    ("fmi2-dependencies-kind", "an unknown kind"): [
        ("fmi2-dependencies-kind", "bounces (Outputs)",
         "unknown dependenciesKind Dependent"),
    ],
    ("fmi2-dependencies-kind", "kinds without dependencies"): [
        ("fmi2-dependencies-kind", "body.v (Outputs)",
         "dependenciesKind without dependencies"),
    ],
    ("fmi2-derivative", "one past the last index"): [
        ("fmi2-derivative", "der(body.h)",
         "derivative='14' is not a ScalarVariable index (1..13)"),
    ],
    ("fmi2-derivative", "index 0"): [
        ("fmi2-derivative", "der(body.h)",
         "derivative='0' is not a ScalarVariable index (1..13)"),
    ],
    ("fmi2-derivative", "its own derivative"): [
        ("fmi2-derivative", "der(body.h)",
         "is declared its own derivative"),
    ],
    ("fmi2-derivative", "a derivative attribute on an Integer"): [
        ("fmi2-derivative", "bounces",
         "derivative attribute on a non-Real"),
    ],
    ("fmi2-derivative", "the derivative of an Integer"): [
        ("fmi2-derivative", "der(body.h)",
         "derivative=10 points to bounces, a Integer"),
    ],
    ("fmi2-derivative", "a Derivatives index that is no variable"): [
        ("fmi2-derivative", "Derivatives/Unknown index=99",
         "index '99' is not a ScalarVariable index"),
    ],
    ("fmi2-derivative", "a variable without a derivative attribute in Derivatives"): [
        ("fmi2-derivative", "body.h",
         "listed in Derivatives but has no derivative attribute"),
    ],
    ("fmi2-derivative", "one listed twice in Derivatives"): [
        ("fmi2-derivative", "der(body.v)",
         "listed twice in Derivatives"),
    ],
    ("fmi2-capabilities", "a boolean as yes"): [
        ("fmi2-capabilities", "CoSimulation/@canHandleVariableCommunicationStepSize",
         "'yes' is not a boolean"),
    ],
    ("fmi2-capabilities", "-1 event indicators"): [
        ("fmi2-capabilities", "fmiModelDescription/@numberOfEventIndicators",
         "'-1' is not a non-negative integer"),
    ],
    ("fmi2-capabilities", "a modelIdentifier starting with a digit"): [
        ("fmi2-capabilities", "CoSimulation/@modelIdentifier",
         "'1faulty' is not a C identifier (it prefixes the binary's functions and names the "
         "binary)"),
        ("fmi2-binaries", "CoSimulation",
         "no binaries/<platform>/1faulty.so|.dll|.dylib and no SourceFiles"),
    ],
    ("fmi2-capabilities", "canSerializeFMUstate without canGetAndSetFMUstate"): [
        ("fmi2-capabilities", "CoSimulation",
         "canSerializeFMUstate=true but canGetAndSetFMUstate is false: only a state got with "
         "fmi2GetFMUstate can be serialised"),
    ],
    ("fmi2-capabilities", "maxOutputDerivativeOrder not a number"): [
        ("fmi2-capabilities", "CoSimulation/@maxOutputDerivativeOrder",
         "'x' is not a non-negative integer"),
    ],
    ("fmi2-binaries", "one function missing"): [
        ("fmi2-binaries", "binaries/linux64/faulty.so",
         "does not export 1 function(s) CoSimulation with its declared capabilities needs: "
         "fmi2GetStringStatus"),
    ],
    ("fmi2-binaries", "a function only as the prefix of a longer name"): [
        ("fmi2-binaries", "binaries/linux64/faulty.so",
         "does not export 1 function(s) CoSimulation with its declared capabilities needs: "
         "fmi2GetStringStatus"),
    ],
    ("fmi2-binaries", "no binary and no sources"): [
        ("fmi2-binaries", "CoSimulation",
         "no binaries/<platform>/faulty.so|.dll|.dylib and no SourceFiles"),
    ],
    ("fmi2-binaries", "a binary one folder too deep"): [
        ("fmi2-binaries", "CoSimulation",
         "no binaries/<platform>/faulty.so|.dll|.dylib and no SourceFiles"),
    ],
    ("fmi2-binaries", "a binary of another name"): [
        ("fmi2-binaries", "CoSimulation",
         "no binaries/<platform>/faulty.so|.dll|.dylib and no SourceFiles"),
    ],
    ("fmi2-binaries", "listed sources missing, and no binary"): [
        ("fmi2-binaries", "CoSimulation/SourceFiles/File faulty.c",
         "listed but sources/faulty.c is not in the archive"),
    ],
    ("fmi2-binaries", "five functions missing (four named)"): [
        ("fmi2-binaries", "binaries/linux64/faulty.so",
         "does not export 5 function(s) CoSimulation with its declared capabilities needs: "
         "fmi2GetStatus, fmi2GetRealStatus, fmi2GetIntegerStatus, fmi2GetBooleanStatus ..."),
    ],
    ("fmi2-initial-unknowns", "an index that is no variable, and a calculatedParameter missing"): [
        ("fmi2-initial-unknowns", "InitialUnknowns/Unknown index=14",
         "index '14' is not a ScalarVariable index"),
        ("fmi2-initial-unknowns", "g2",
         "missing from InitialUnknowns (index 13)"),
    ],
    ("fmi2-initial-unknowns", "a parameter listed instead of a calculatedParameter"): [
        ("fmi2-initial-unknowns", "g2",
         "missing from InitialUnknowns (index 13)"),
        ("fmi2-initial-unknowns", "g",
         "listed in InitialUnknowns (index 6) but is not an initial unknown"),
    ],
    ("fmi2-initial-unknowns", "a parameter listed twice"): [
        ("fmi2-initial-unknowns", "g",
         "listed in InitialUnknowns (index 6) but is not an initial unknown"),
        ("fmi2-initial-unknowns", "g",
         "listed twice in InitialUnknowns"),
    ],
    ("fmi2-dependencies", "a repeated index after an unknown without dependencies"): [
        ("fmi2-dependencies", "bounces (Outputs)",
         "dependencies '9 9' are not strictly ascending"),
    ],
    ("fmi2-dependencies", "two indices that are no variable, then a repeated index"): [
        ("fmi2-dependencies", "h_out (Outputs)",
         "dependencies 0 14 not ScalarVariable indices (1..13)"),
        ("fmi2-dependencies", "bounces (Outputs)",
         "dependencies '9 9' are not strictly ascending"),
    ],
    ("fmi2-dependencies-kind", "kinds without dependencies, then two unknown kinds"): [
        ("fmi2-dependencies-kind", "body.v (Outputs)",
         "dependenciesKind without dependencies"),
        ("fmi2-dependencies-kind", "bounces (Outputs)",
         "unknown dependenciesKind Fixed Dependent"),
    ],
    ("fmi2-capabilities", "needs... and provides... flags as yes"): [
        ("fmi2-capabilities", "CoSimulation/@needsExecutionTool",
         "'yes' is not a boolean"),
        ("fmi2-capabilities", "CoSimulation/@providesDirectionalDerivative",
         "'yes' is not a boolean"),
    ],
    ("fmi2-start", "initial=exact without one"): [
        ("fmi2-start", "body.h",
         "no start value although initial=exact"),
    ],
    ("fmi2-min-max", "an Enumeration's min above its max"): [
        ("fmi2-min-max", "mode",
         "min=2 is greater than max=1"),
    ],
    ("fmi2-min-max", "max below the type's min after a Boolean"): [
        ("fmi2-min-max", "g2",
         "min=0 is greater than max=-1"),
    ],
    ("fmi2-start-range", "start beside a one-point range (min == max)"): [
        ("fmi2-start-range", "e",
         "start=0.8 is above max=0.7"),
    ],
    ("fmi2-start-range", "a start that does not parse, then one above max"): [
        ("fmi2-start-range", "mode",
         "start=2 is above max=1"),
    ],
    ("fmi2-alias", "aliases of two units, one from the declared type"): [
        ("fmi2-alias", "valueReference 5 (Real: g, g_alias)",
         "aliases (one value) with different units (g: m/s2, g_alias: m)"),
    ],
    ("fmi2-alias", "Integer constant aliases 2^53 and 2^53 + 1 (compared as integers)"): [
        ("fmi2-alias", "valueReference 20 (Integer: i1, i2)",
         "constant aliases with different start values"),
    ],
    ("fmi2-binaries", "four functions missing (all named)"): [
        ("fmi2-binaries", "binaries/linux64/faulty.so",
         "does not export 4 function(s) CoSimulation with its declared capabilities needs: "
         "fmi2GetRealStatus, fmi2GetIntegerStatus, fmi2GetBooleanStatus, fmi2GetStringStatus"),
    ],
}
SAYS_TOGETHER = {
    "an Integer independent variable": [
        ("fmi2-continuous-real", "time",
         'a Integer variable has variability="continuous"'),
        ("fmi2-independent", "time",
         "the independent variable is a Integer"),
        ("fmi2-alias", "valueReference 0 (Integer: time, mode)",
         "the independent variable has an alias"),
    ],
    "an unknown dependenciesKind at an index that is no variable": [
        ("fmi2-outputs", "Outputs/Unknown index=14",
         "index '14' is not a ScalarVariable index (1..13)"),
        ("fmi2-dependencies-kind", "index 14 (Outputs)",
         "unknown dependenciesKind Dependent"),
    ],
    "no modelIdentifier": [
        ("fmi2-capabilities", "CoSimulation/@modelIdentifier",
         "None is not a C identifier (it prefixes the binary's functions and names the binary)"),
        ("fmi2-binaries", "CoSimulation",
         "no binaries/<platform>/.so|.dll|.dylib and no SourceFiles"),
    ],
    "a start missing after a variable the table does not allow": [
        ("fmi2-causality-variability", "e",
         "causality 'Parameter' is unknown"),
        ("fmi2-start", "mode",
         "no start value although causality=input"),
    ],
    "a start above max after an inverted range": [
        ("fmi2-min-max", "e",
         "min=0.7000000001 is greater than max=0.7"),
        ("fmi2-start-range", "mode",
         "start=2 is above max=1"),
    ],
}


def test_every_failing_edge_has_its_findings_written_down():
    assert set(SAYS) == {(rule, what) for rule, (_, failing) in EDGES.items()
                         for what, _ in failing}
    assert set(SAYS_TOGETHER) == set(TOGETHER)


@pytest.mark.parametrize(("rule", "what", "case"), [
    pytest.param(rule, what, case, id=f"{rule}: {what}")
    for rule, (_, failing) in EDGES.items() for what, case in failing])
def test_what_a_failing_edge_says(rule, what, case):
    found = fmi2_rules.check_model(model_of(case))
    assert [(f.rule, f.subject, f.message) for f in found] == SAYS[rule, what]
    assert not any(f.warning for f in found)


@pytest.mark.parametrize("what", TOGETHER)
def test_what_a_defect_of_two_rules_says(what):
    found = fmi2_rules.check_model(model_of(TOGETHER[what]))
    assert [(f.rule, f.subject, f.message) for f in found] == SAYS_TOGETHER[what]
    assert not any(f.warning for f in found)


def test_listed_sources_missing_beside_a_complete_binary_are_a_warning(tmp_path):
    (f,) = fmi2_rules.check_model(model_of((SOURCES, exports(CS_FUNCTIONS))))
    assert (f.rule, f.subject, f.warning) == ("fmi2-binaries",
                                              "CoSimulation/SourceFiles/File faulty.c", True)
    assert f.message == ("listed but sources/faulty.c is not in the archive (the FMU runs "
                         f"from {BINARY}; SourceFiles is only meaningful for a source code "
                         "FMU)")
    report = fmi2_rules.check_fmu(archive(tmp_path, SOURCES))
    assert (report.status, report.findings, report.warnings) == ("passed", [], [f])
    assert report.note == f"{len(fmi2_rules.RULES)} rules, 0 violations, 1 warning(s)"
    passed, details, ids, skipped = fmi2_rules.check(archive(tmp_path, SOURCES))
    assert (passed, ids, skipped) == (True, [], False)
    assert details == [report.note, "warning: " + fmi2_rules.format_finding(f)]
    # beside a violation the warning is still said, and counted in the note
    path = archive(tmp_path, SOURCES.replace('name="e" ', 'name="g" '), name="named.fmu")
    report = fmi2_rules.check_fmu(path)
    assert (report.status, report.rule_ids, report.warnings) == ("failed", ["fmi2-name-unique"],
                                                                [f])
    assert report.note == "1 violation(s) of 1 rule(s): fmi2-name-unique, 1 warning(s)"
    assert fmi2_rules.check(path)[1][-1] == "warning: " + fmi2_rules.format_finding(f)
    # without a complete binary the missing sources are an error
    path = archive(tmp_path, SOURCES, exports(CS_FUNCTIONS[:-1]), name="short.fmu")
    report = fmi2_rules.check_fmu(path)
    assert report.status == "failed" and report.warnings == []
    assert [g.rule for g in report.findings] == ["fmi2-binaries", "fmi2-binaries"]


def test_a_model_without_an_archive_reader_checks_no_exports():
    model = model_of((fmi2_corpus.RICH_XML, b"no symbols at all"))
    assert fmi2_rules.check_model(model)[0].rule == "fmi2-binaries"
    model.archive = None  # a Model read from its XML alone: the members, not their bytes
    assert fmi2_rules.check_model(model) == []
