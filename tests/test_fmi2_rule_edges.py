"""Every static FMI 2.0 rule at its edge: a case on the boundary that passes and the
nearest one that fails (start == min is legal, start a hair below it is not; strictly
ascending dependencies pass, a repeated index does not; ...).

Each case edits the good, rich modelDescription of tests/fmi2_corpus.py (``RICH_XML``,
flagged by no rule) in one place and checks which rules flag it: none for the
passing side, exactly the rule for the failing side. Pure Python, no FMU is built.
"""

import fmi2_corpus
import pytest

from orchestrator.engine.validate import fmi2_rules
from orchestrator.engine.validate.fmi2_model import parse_model_description
from orchestrator.engine.validate.fmi2_rules_structure import COMMON_FUNCTIONS, INTERFACE_FUNCTIONS

BINARY = "binaries/linux64/faulty.so"


def edit(*pairs):
    """RICH_XML with each (old, new) replaced; each ``old`` must occur exactly once."""
    xml = fmi2_corpus.RICH_XML
    for old, new in pairs:
        assert xml.count(old) == 1, old
        xml = xml.replace(old, new)
    return xml


def exports(functions):
    """The bytes of a fake shared library naming ``functions`` as NUL-terminated symbols."""
    return b"\x7fELF...." + b"".join(f.encode() + b"\0" for f in functions)


CS_FUNCTIONS = list(COMMON_FUNCTIONS) + list(INTERFACE_FUNCTIONS["CoSimulation"])


def model_of(case):
    xml, binary = case if isinstance(case, tuple) else (case, exports(CS_FUNCTIONS))
    model = parse_model_description(xml)
    model.members = ["modelDescription.xml", BINARY]
    model.archive = {BINARY: binary}.get
    return model


def rules_of(case):
    return sorted({f.rule for f in fmi2_rules.check_model(model_of(case))})


E = '<Real start="0.7" min="0.5" max="1"/>'  # parameter e
G = '<Real declaredType="Acceleration" start="9.81" max="100"/>'  # g; the type has min="0"
BOUNCES = ('<Unknown index="10" dependencies="9" dependenciesKind="dependent"/>\n    '
           '</Outputs>')
CS = '<CoSimulation modelIdentifier="faulty" canHandleVariableCommunicationStepSize="true"/>'
DE = '<DefaultExperiment startTime="0" stopTime="3" tolerance="1e-6" stepSize="0.01"/>'

# rule: [(what, passing case), ...], [(what, failing case), ...]
EDGES = {
    "fmi2-guid": (
        [("a one-character guid", edit(('guid="{3f1d2f8e-52c4-4c1e-9d53-6c2b1f0e0a11}"',
                                        'guid="x"')))],
        [("a guid of blanks", edit(('guid="{3f1d2f8e-52c4-4c1e-9d53-6c2b1f0e0a11}"',
                                    'guid="   "')))]),
    "fmi2-default-experiment": (
        [("stopTime == startTime", edit((DE, '<DefaultExperiment startTime="1" stopTime="1" '
                                             'tolerance="1e-6" stepSize="0.01"/>'))),
         ("the smallest positive tolerance and step", edit((DE, '<DefaultExperiment '
                                                               'startTime="0" stopTime="3" '
                                                               'tolerance="5e-324" '
                                                               'stepSize="5e-324"/>')))],
        [("stopTime a hair before startTime", edit((DE, '<DefaultExperiment startTime="1" '
                                                        'stopTime="0.9999999999" '
                                                        'tolerance="1e-6" stepSize="0.01"/>'))),
         ("tolerance 0", edit(('tolerance="1e-6"', 'tolerance="0"'))),
         ("stepSize 0", edit(('stepSize="0.01"', 'stepSize="0"'))),
         ("stopTime inf", edit(('stopTime="3"', 'stopTime="inf"')))]),
    "fmi2-name-unique": (
        [("names that differ only in case", edit(('name="e" ', 'name="G" ')))],
        [("a name repeated", edit(('name="e" ', 'name="g" ')))]),
    "fmi2-naming": (
        [("der(name, order)", edit(('name="der(body.v)"', 'name="der(body.h,2)"'))),
         ("several array indices", edit(('name="wheel[1].angle"', 'name="wheel[1,2].angle"'))),
         ("any name under flat", edit(('variableNamingConvention="structured"',
                                       'variableNamingConvention="flat"'),
                                      ('name="wheel[1].angle"', 'name="2 wheels!"')))],
        [("empty indices", edit(('name="wheel[1].angle"', 'name="wheel[].angle"'))),
         ("an empty part", edit(('name="wheel[1].angle"', 'name="wheel..angle"'))),
         ("an unknown convention", edit(('variableNamingConvention="structured"',
                                         'variableNamingConvention="Structured"')))]),
    "fmi2-value-reference": (
        [("the largest unsigned 32-bit value", edit(('name="e" valueReference="6"',
                                                     'name="e" valueReference="4294967295"')))],
        [("one more", edit(('name="e" valueReference="6"',
                            'name="e" valueReference="4294967296"'))),
         ("a signed one", edit(('name="e" valueReference="6"', 'name="e" valueReference="-6"')))]),
    "fmi2-causality-variability": (
        [("a fixed parameter", edit(('causality="parameter" variability="tunable"',
                                     'causality="parameter" variability="fixed"')))],
        [("a discrete parameter", edit(('causality="parameter" variability="tunable"',
                                        'causality="parameter" variability="discrete"')))]),
    "fmi2-continuous-real": (
        [("a discrete Integer", fmi2_corpus.RICH_XML)],
        [("a continuous Integer", edit(('variability="discrete"><Integer/>',
                                        'variability="continuous"><Integer/>')))]),
    "fmi2-independent": (
        [("one independent Real", fmi2_corpus.RICH_XML)],
        [("a second one", edit(('</ModelVariables>',
                                '<ScalarVariable name="t2" valueReference="90" '
                                'causality="independent" variability="continuous"><Real/>'
                                '</ScalarVariable></ModelVariables>')))]),
    "fmi2-initial": (
        [("a calculatedParameter with initial=approx", edit(
            ('causality="calculatedParameter"\n      variability="fixed"><Real '
             'declaredType="Acceleration"/>',
             'causality="calculatedParameter"\n      variability="fixed" initial="approx"><Real '
             'declaredType="Acceleration" start="9.81"/>')))],
        [("a calculatedParameter with initial=exact", edit(
            ('causality="calculatedParameter"\n      variability="fixed">',
             'causality="calculatedParameter"\n      variability="fixed" initial="exact">')))]),
    "fmi2-start": (
        [("initial=approx with a start", fmi2_corpus.RICH_XML)],
        [("initial=approx without one", edit(('initial="approx"><Real start="0"/>',
                                              'initial="approx"><Real/>'))),
         ("a calculated output with one", edit(('variability="discrete"><Integer/>',
                                                'variability="discrete"><Integer start="0"/>'
                                                )))]),
    "fmi2-min-max": (
        [("min == max (start on both)", edit((E, '<Real start="0.7" min="0.7" max="0.7"/>')))],
        [("min a hair above max", edit((E, '<Real start="0.7" min="0.7000000001" '
                                           'max="0.7"/>'))),
         ("max below the declared type's min", edit((G, '<Real declaredType="Acceleration" '
                                                        'start="9.81" max="-1"/>')))]),
    "fmi2-start-range": (
        [("start == min", edit((E, '<Real start="0.5" min="0.5" max="1"/>'))),
         ("start == max", edit((E, '<Real start="1" min="0.5" max="1"/>'))),
         ("start == the declared type's min", edit((G, '<Real declaredType="Acceleration" '
                                                       'start="0" max="100"/>')))],
        [("start a hair below min", edit((E, '<Real start="0.4999999999" min="0.5" max="1"/>'))),
         ("start a hair above max", edit((E, '<Real start="1.0000000001" min="0.5" max="1"/>'))),
         ("start below the declared type's min", edit((G, '<Real declaredType="Acceleration" '
                                                          'start="-1e-9" max="100"/>')))]),
    "fmi2-nominal": (
        [("the smallest positive nominal", edit((E, '<Real start="0.7" min="0.5" max="1" '
                                                    'nominal="5e-324"/>')))],
        [("nominal -0", edit((E, '<Real start="0.7" min="0.5" max="1" nominal="-0.0"/>'))),
         ("nominal inf", edit((E, '<Real start="0.7" min="0.5" max="1" nominal="inf"/>'))),
         ("a type's nominal 0", edit(('nominal="10"', 'nominal="0"')))]),
    "fmi2-unit": (
        [("a defined unit", edit((E, '<Real start="0.7" min="0.5" max="1" unit="s"/>')))],
        [("the unit in another case", edit((E, '<Real start="0.7" min="0.5" max="1" '
                                               'unit="S"/>')))]),
    "fmi2-display-unit": (
        [("a defined display unit", fmi2_corpus.RICH_XML)],
        [("the display unit in another case", edit(('displayUnit="mm"', 'displayUnit="MM"'))),
         ("a display unit without a unit", edit((E, '<Real start="0.7" min="0.5" max="1" '
                                                    'displayUnit="mm"/>')))]),
    "fmi2-declared-type": (
        [("an Enumeration of an Enumeration type", fmi2_corpus.RICH_XML)],
        [("a Real of an Enumeration type", edit((E, '<Real start="0.7" min="0.5" max="1" '
                                                    'declaredType="Mode"/>')))]),
    "fmi2-vr-unique": (
        [("one variable with a start in an alias set", fmi2_corpus.RICH_XML),
         ("the same valueReference in two base types", edit(
             ('name="bounces" valueReference="1"', 'name="bounces" valueReference="6"')))],
        [("two with a start", edit(('name="wheel[1].angle" valueReference="7"',
                                    'name="wheel[1].angle" valueReference="6"')))]),
    "fmi2-alias": (
        [("aliases of one unit", fmi2_corpus.RICH_XML)],
        [("aliases of two units", edit(('causality="output">\n      <Real unit="m"/>',
                                        'causality="output">\n      <Real unit="m/s"/>')))]),
    "fmi2-outputs": (
        [("every output once", fmi2_corpus.RICH_XML)],
        [("an output twice", edit((BOUNCES, BOUNCES.replace(
            '</Outputs>', '<Unknown index="10"/></Outputs>'))))]),
    "fmi2-initial-unknowns": (
        [("ascending", fmi2_corpus.RICH_XML)],
        [("two swapped", edit(('<Unknown index="3" dependencies="4"/>\n      '
                               '<Unknown index="5" dependencies="6"/>',
                               '<Unknown index="5" dependencies="6"/>\n      '
                               '<Unknown index="3" dependencies="4"/>'))),
         ("one listed twice", edit(('<Unknown index="13" dependencies="6"/>',
                                    '<Unknown index="13" dependencies="6"/>'
                                    '<Unknown index="13" dependencies="6"/>')))]),
    "fmi2-dependencies": (
        [("strictly ascending Knowns (time, a state, an input)", edit(
            (BOUNCES, '<Unknown index="10" dependencies="1 2 9"/>\n    </Outputs>'))),
         ("none", edit((BOUNCES, '<Unknown index="10" dependencies=""/>\n    </Outputs>')))],
        [("a repeated index", edit((BOUNCES, '<Unknown index="10" dependencies="2 9 9"/>\n    '
                                             '</Outputs>'))),
         ("descending", edit((BOUNCES, '<Unknown index="10" dependencies="9 2"/>\n    '
                                       '</Outputs>'))),
         ("one past the last index", edit((BOUNCES, '<Unknown index="10" dependencies="14"/>'
                                                    '\n    </Outputs>'))),
         ("index 0", edit((BOUNCES, '<Unknown index="10" dependencies="0"/>\n    </Outputs>'))),
         ("itself", edit((BOUNCES, '<Unknown index="10" dependencies="10"/>\n    </Outputs>')))]),
    "fmi2-dependencies-kind": (
        [("one kind per dependency", edit((BOUNCES, '<Unknown index="10" dependencies="2 9" '
                                                    'dependenciesKind="fixed dependent"/>'
                                                    '\n    </Outputs>')))],
        [("one kind fewer", edit((BOUNCES, '<Unknown index="10" dependencies="2 9" '
                                           'dependenciesKind="fixed"/>\n    </Outputs>'))),
         ("an unknown kind", edit(('dependenciesKind="dependent"',
                                   'dependenciesKind="Dependent"')))]),
    "fmi2-derivative": (
        [("a state's derivative", fmi2_corpus.RICH_XML)],
        [("one past the last index", edit(('derivative="2"', 'derivative="14"'))),
         ("index 0", edit(('derivative="2"', 'derivative="0"'))),
         ("its own derivative", edit(('derivative="2"', 'derivative="3"')))]),
    "fmi2-capabilities": (
        [("booleans as 1/0", edit((CS, '<CoSimulation modelIdentifier="faulty" '
                                       'canHandleVariableCommunicationStepSize="1" '
                                       'canInterpolateInputs="0"/>'))),
         ("no event indicators", edit(('variableNamingConvention="structured"',
                                       'variableNamingConvention="structured" '
                                       'numberOfEventIndicators="0"')))],
        [("a boolean as yes", edit(('canHandleVariableCommunicationStepSize="true"',
                                    'canHandleVariableCommunicationStepSize="yes"'))),
         ("-1 event indicators", edit(('variableNamingConvention="structured"',
                                       'variableNamingConvention="structured" '
                                       'numberOfEventIndicators="-1"'))),
         ("a modelIdentifier starting with a digit", (
             edit(('modelIdentifier="faulty"', 'modelIdentifier="1faulty"')),
             exports(CS_FUNCTIONS)))]),
    "fmi2-binaries": (
        [("every function exported", (fmi2_corpus.RICH_XML, exports(CS_FUNCTIONS))),
         ("Mach-O names with a leading underscore", (
             fmi2_corpus.RICH_XML, exports("_" + f for f in CS_FUNCTIONS)))],
        [("one function missing", (fmi2_corpus.RICH_XML, exports(CS_FUNCTIONS[:-1]))),
         ("a function only as the prefix of a longer name", (
             fmi2_corpus.RICH_XML,
             exports(CS_FUNCTIONS[:-1]) + CS_FUNCTIONS[-1].encode() + b"X\0"))]),
}


def test_every_rule_has_an_edge_on_both_sides():
    assert set(EDGES) == set(fmi2_rules.RULES_BY_ID)
    assert all(passing and failing for passing, failing in EDGES.values())


def test_the_rich_model_is_clean():
    assert rules_of(fmi2_corpus.RICH_XML) == []


@pytest.mark.parametrize(("rule", "case"), [
    pytest.param(rule, case, id=f"{rule}: {what}")
    for rule, (passing, _) in EDGES.items() for what, case in passing])
def test_edge_that_passes(rule, case):
    assert rules_of(case) == []


@pytest.mark.parametrize(("rule", "case"), [
    pytest.param(rule, case, id=f"{rule}: {what}")
    for rule, (_, failing) in EDGES.items() for what, case in failing])
def test_edge_that_fails(rule, case):
    found = rules_of(case)
    if rule == "fmi2-capabilities" and "1faulty" in str(case):
        assert rule in found  # the binary is named after it too: fmi2-binaries also fails
    else:
        assert found == [rule]


# -- what each failing edge says: every finding (rule, subject, message), in rule order --------
#
# The messages are what a user reads in `validate`'s output; a rule that flags the right
# variable but says the wrong thing (the wrong bound, the wrong index, the wrong list) fails here.

SAYS = {
    ("fmi2-guid", "a guid of blanks"): [
        ("fmi2-guid", "fmiModelDescription",
         "the guid attribute is empty"),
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
    ("fmi2-value-reference", "one more"): [
        ("fmi2-value-reference", "e",
         "valueReference '4294967296' is not an unsigned 32-bit integer"),
    ],
    ("fmi2-value-reference", "a signed one"): [
        ("fmi2-value-reference", "e",
         "valueReference '-6' is not an unsigned 32-bit integer"),
    ],
    ("fmi2-causality-variability", "a discrete parameter"): [
        ("fmi2-causality-variability", "e",
         "causality=parameter with variability=discrete is not allowed: parameters are fixed or "
         "tunable by definition"),
    ],
    ("fmi2-continuous-real", "a continuous Integer"): [
        ("fmi2-continuous-real", "bounces",
         'a Integer variable has variability="continuous"'),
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
    ("fmi2-start", "initial=approx without one"): [
        ("fmi2-start", "wheel[1].angle",
         "no start value although initial=approx"),
    ],
    ("fmi2-start", "a calculated output with one"): [
        ("fmi2-start", "bounces",
         "start=0 although initial=calculated"),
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
    ("fmi2-display-unit", "the display unit in another case"): [
        ("fmi2-display-unit", "body.h",
         "displayUnit 'MM' is not a DisplayUnit of unit 'm'"),
    ],
    ("fmi2-display-unit", "a display unit without a unit"): [
        ("fmi2-display-unit", "e",
         "displayUnit 'mm' without a unit to convert from"),
    ],
    ("fmi2-declared-type", "a Real of an Enumeration type"): [
        ("fmi2-declared-type", "e",
         "a Real variable declares type 'Mode', which is a Enumeration"),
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
    ("fmi2-outputs", "an output twice"): [
        ("fmi2-outputs", "bounces",
         "listed twice in Outputs (index 10)"),
    ],
    ("fmi2-initial-unknowns", "two swapped"): [
        ("fmi2-initial-unknowns", "InitialUnknowns",
         "not ordered by ScalarVariable index"),
    ],
    ("fmi2-initial-unknowns", "one listed twice"): [
        ("fmi2-initial-unknowns", "g2",
         "listed twice in InitialUnknowns"),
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
    ("fmi2-dependencies-kind", "one kind fewer"): [
        ("fmi2-dependencies-kind", "bounces (Outputs)",
         "1 dependenciesKind for 2 dependencies"),
    ],
    ("fmi2-dependencies-kind", "an unknown kind"): [
        ("fmi2-dependencies-kind", "bounces (Outputs)",
         "unknown dependenciesKind Dependent"),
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
}


def test_every_failing_edge_has_its_findings_written_down():
    assert set(SAYS) == {(rule, what) for rule, (_, failing) in EDGES.items()
                         for what, _ in failing}


@pytest.mark.parametrize(("rule", "what", "case"), [
    pytest.param(rule, what, case, id=f"{rule}: {what}")
    for rule, (_, failing) in EDGES.items() for what, case in failing])
def test_what_a_failing_edge_says(rule, what, case):
    found = fmi2_rules.check_model(model_of(case))
    assert [(f.rule, f.subject, f.message) for f in found] == SAYS[rule, what]
    assert not any(f.warning for f in found)


# -- what the findings say, and the helpers the rules share -----------------------------------

@pytest.mark.parametrize(("rule", "case"), [
    pytest.param(rule, case, id=f"{rule}: {what}")
    for rule, (_, failing) in EDGES.items() for what, case in failing])
def test_every_finding_names_its_subject_and_says_what_is_wrong(rule, case):
    for f in fmi2_rules.check_model(model_of(case)):
        assert f.rule in fmi2_rules.RULES_BY_ID
        assert isinstance(f.subject, str) and f.subject.strip()
        assert isinstance(f.message, str) and len(f.message) > 8
        assert fmi2_rules.format_finding(f).startswith(f"{f.subject}: {f.message} [{f.rule}, ")


def test_dependency_findings_name_the_list():
    model = model_of(edit((BOUNCES, '<Unknown index="10" dependencies="9 9"/>\n    </Outputs>'),
                          ('<Unknown index="3" dependencies="4" dependenciesKind="constant"/>',
                           '<Unknown index="3" dependencies="4 4"/>'),
                          ('<Unknown index="10" dependencies="9"/>\n      <Unknown index="13"',
                           '<Unknown index="10" dependencies="9 9"/>\n      <Unknown index="13"'
                           )))
    subjects = sorted(f.subject for f in fmi2_rules.check_model(model)
                      if f.rule == "fmi2-dependencies")
    assert subjects == ["bounces (InitialUnknowns)", "bounces (Outputs)",
                        "der(body.h) (Derivatives)"]


@pytest.mark.parametrize(("causality", "words"), [
    ("parameter", "parameters are fixed or tunable by definition"),
    ("calculatedParameter", "parameters are fixed or tunable by definition"),
    ("input", "an input must be able to change during the simulation (a fixed or tunable "
              "value is a parameter)"),
    ("output", "a fixed or tunable output is a calculatedParameter"),
    ("independent", "the independent variable (time) is continuous"),
    ("local", "not a cell of the table"),
])
def test_the_reason_a_cell_is_not_allowed(causality, words):
    from orchestrator.engine.validate.fmi2_rulebase import invalid_cell_reason

    assert invalid_cell_reason(causality, "constant") == words


def test_flags_are_true_only_as_true_or_1():
    from orchestrator.engine.validate.fmi2_rules_structure import _true

    for value, expected in (("true", True), ("1", True), ("false", False), ("0", False),
                            ("TRUE", False), ("yes", False)):
        assert _true({"canGetAndSetFMUstate": value}, "canGetAndSetFMUstate") is expected
        assert _true({"other": "true"}, "canGetAndSetFMUstate") is False  # absent: false


def test_the_functions_a_declaration_needs():
    from orchestrator.engine.validate.fmi2_rules_structure import (
        CAPABILITY_FUNCTIONS,
        required_functions,
    )

    base = list(COMMON_FUNCTIONS) + list(INTERFACE_FUNCTIONS["CoSimulation"])
    assert required_functions("CoSimulation", {}) == base
    assert required_functions("CoSimulation", {"maxOutputDerivativeOrder": "0"}) == base
    assert required_functions("CoSimulation", {"maxOutputDerivativeOrder": " "}) == base
    assert required_functions("CoSimulation", {"maxOutputDerivativeOrder": "2"}) == [
        *base, "fmi2GetRealOutputDerivatives"]
    for flag, functions in CAPABILITY_FUNCTIONS.items():
        for on in ("true", "1"):
            assert required_functions("CoSimulation", {flag: on}) == [*base, *functions]
        assert required_functions("CoSimulation", {flag: "false"}) == base
    me = required_functions("ModelExchange", {"maxOutputDerivativeOrder": "2"})
    assert me == list(COMMON_FUNCTIONS) + list(INTERFACE_FUNCTIONS["ModelExchange"])
    both = required_functions("CoSimulation", {"canGetAndSetFMUstate": "true",
                                               "canSerializeFMUstate": "true"})
    assert len(both) == len(set(both)) == len(base) + 6


@pytest.mark.parametrize(("where", "old", "new", "required"), [
    ("the rich model", None, None, {3, 5, 8, 10, 13}),
    ("an output with initial=exact is known", 'name="h_out" valueReference="1" '
     'causality="output">', 'name="h_out" valueReference="1" causality="output" '
     'initial="exact">', {3, 5, 10, 13}),
    ("an output with initial=approx is not", 'name="bounces" valueReference="1" '
     'causality="output"', 'name="bounces" valueReference="1" causality="output" '
     'initial="approx"', {3, 5, 8, 10, 13}),
    ("a state with initial=approx is an unknown", 'name="body.h" valueReference="1" '
     'causality="output" initial="exact"', 'name="body.h" valueReference="1" '
     'causality="output" initial="approx"', {2, 3, 5, 8, 10, 13}),
    ("a derivative with initial=exact is known", 'name="der(body.v)" valueReference="4">',
     'name="der(body.v)" valueReference="4" initial="exact">', {3, 8, 10, 13}),
])
def test_which_variables_are_initial_unknowns(where, old, new, required):
    from orchestrator.engine.validate.fmi2_rules_structure import required_initial_unknowns

    xml = fmi2_corpus.RICH_XML if old is None else edit((old, new))
    assert required_initial_unknowns(parse_model_description(xml)) == required


# -- the checker on an archive (a zip written here: the rules read the binary as bytes) ------

def archive(tmp_path, xml=fmi2_corpus.RICH_XML, binary=None, name="rich.fmu"):
    import zipfile

    path = tmp_path / name
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("modelDescription.xml", xml)
        zf.writestr(BINARY, exports(CS_FUNCTIONS) if binary is None else binary)
    return str(path)


def test_check_fmu_passes_a_clean_archive_and_says_how_many_rules(tmp_path):
    report = fmi2_rules.check_fmu(archive(tmp_path))
    assert (report.status, report.findings, report.rule_ids) == ("passed", [], [])
    assert report.note == f"{len(fmi2_rules.RULES)} rules, 0 violations"
    assert fmi2_rules.check(archive(tmp_path)) == (True, [report.note], [], False)


def test_check_fmu_counts_violations_and_rules(tmp_path):
    xml = edit((E, '<Real start="2" min="0.5" max="1"/>'), ('name="e" ', 'name="g" '))
    path = archive(tmp_path, xml, exports(CS_FUNCTIONS[:-1]))
    report = fmi2_rules.check_fmu(path)
    assert report.status == "failed"
    assert report.rule_ids == ["fmi2-binaries", "fmi2-name-unique", "fmi2-start-range"]
    assert report.note == ("3 violation(s) of 3 rule(s): fmi2-binaries, fmi2-name-unique, "
                           "fmi2-start-range")
    passed, details, ids, skipped = fmi2_rules.check(path)
    assert (passed, ids, skipped) == (False, report.rule_ids, False)
    assert details[0] == report.note
    assert details[1:] == [fmi2_rules.format_finding(f) for f in report.findings]
    (binaries,) = [f for f in report.findings if f.rule == "fmi2-binaries"]
    assert binaries.subject == BINARY
    assert binaries.message == (f"does not export 1 function(s) CoSimulation with its declared "
                                f"capabilities needs: {CS_FUNCTIONS[-1]}")


@pytest.mark.parametrize(("old", "new", "note"), [
    ('fmiVersion="2.0"', 'fmiVersion="3.0"', "FMI 3.0: not checked by these rules (they are "
     "the FMI 2.0 rules)"),
    ('<CoSimulation modelIdentifier="faulty"', '<ModelExchange modelIdentifier="faulty"',
     "Model Exchange-only FMU: not checked by these rules (they cover FMI 2.0 Co-Simulation "
     "FMUs)"),
])
def test_other_versions_and_model_exchange_only_are_not_checked(tmp_path, old, new, note):
    report = fmi2_rules.check_fmu(archive(tmp_path, edit((old, new))))
    assert (report.status, report.findings, report.note) == ("not-checked", [], note)
    assert fmi2_rules.check(archive(tmp_path, edit((old, new)))) == (True, [note], [], True)


def test_an_unreadable_archive_fails_with_a_note(tmp_path):
    path = tmp_path / "broken.fmu"
    path.write_bytes(b"not a zip")
    report = fmi2_rules.check_fmu(str(path))
    assert report.status == "failed" and report.findings == []
    assert report.note.startswith("cannot read the FMU: ")
    assert fmi2_rules.check(str(path))[0] is False


def test_the_rules_table_lists_id_section_title_and_fix():
    lines = fmi2_rules.rules_table().splitlines()
    width = max(len(r.id) for r in fmi2_rules.RULES)
    assert lines[0] == f"{'rule':<{width}}  {'FMI 2.0':<12}  what it checks / fix"
    first = fmi2_rules.RULES[0]
    assert lines[1] == f"{first.id:<{width}}  {'§' + first.section:<12}  {first.title}"
    assert lines[2] == f"{'':<{width}}  {'':<12}  fix: {first.fix}"
    assert lines[-1] == f"{len(fmi2_rules.RULES)} rules"
    assert len(lines) == 2 + 2 * len(fmi2_rules.RULES)


# -- integers beyond 2^53, missing pieces, and one defect not hiding the next ------------------

BIG = 2**53  # 9007199254740992: the first integer a double cannot tell from its successor
BOUNCES_VAR = '<ScalarVariable name="bounces" valueReference="1" causality="output"\n' \
              '      variability="discrete"><Integer/>'


def integer_bounds(start, lo=None, hi=None):
    attrs = f' start="{start}"' + (f' min="{lo}"' if lo is not None else "") + (
        f' max="{hi}"' if hi is not None else "")
    return edit((BOUNCES_VAR, BOUNCES_VAR.replace('variability="discrete"><Integer/>',
                                                  f'variability="discrete" initial="approx">'
                                                  f'<Integer{attrs}/>')))


@pytest.mark.parametrize(("start", "lo", "hi", "found"), [
    (BIG + 1, BIG + 1, None, []), (BIG + 1, None, BIG + 1, []),
    (BIG, BIG + 1, None, ["fmi2-start-range"]), (BIG + 2, None, BIG + 1, ["fmi2-start-range"]),
    (BIG, BIG + 1, BIG, ["fmi2-min-max"]),
])
def test_integer_ranges_are_compared_as_integers(start, lo, hi, found):
    assert rules_of(integer_bounds(start, lo, hi)) == found


def test_enumeration_ranges_are_compared_as_integers():
    xml = edit(('<Enumeration declaredType="Mode" start="1"/>',
                f'<Enumeration declaredType="Mode" start="{BIG}" min="{BIG + 1}"/>'))
    assert rules_of(xml) == ["fmi2-start-range"]


def test_a_derivatives_entry_that_is_no_variable_is_reported_not_a_crash():
    xml = edit(('<Unknown index="5" dependencies=""/>\n    </Derivatives>',
                '<Unknown index="5" dependencies=""/><Unknown index="99"/>\n    </Derivatives>'))
    assert rules_of(xml) == ["fmi2-derivative"]


def test_a_derivative_with_initial_approx_is_an_initial_unknown():
    from orchestrator.engine.validate.fmi2_rules_structure import required_initial_unknowns

    xml = edit(('name="der(body.v)" valueReference="4"><Real derivative="4" unit="m/s2"/>',
                'name="der(body.v)" valueReference="4" initial="approx"><Real derivative="4" '
                'unit="m/s2" start="0"/>'))
    assert 5 in required_initial_unknowns(parse_model_description(xml))
    assert rules_of(xml) == []


def test_a_variable_without_a_value_reference_or_a_type_is_reported_not_a_crash():
    xml = edit(('<ScalarVariable name="e" valueReference="6" ', '<ScalarVariable name="e" '))
    assert rules_of(xml) == ["fmi2-value-reference"]
    xml = edit(('</ModelVariables>', '<ScalarVariable name="untyped" valueReference="3" '
                                     'causality="local" variability="discrete"/>'
                                     '</ModelVariables>'))
    fmi2_rules.check_model(model_of(xml))  # whatever it finds, it does not fall over


def test_a_bad_value_reference_does_not_hide_a_later_alias_defect():
    xml = edit(('name="e" valueReference="6"', 'name="e" valueReference="-6"'),
               ('causality="output">\n      <Real unit="m"/>',
                'causality="output">\n      <Real unit="m/s"/>'))
    assert rules_of(xml) == ["fmi2-alias", "fmi2-value-reference"]
