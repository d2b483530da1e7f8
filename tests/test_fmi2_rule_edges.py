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
from orchestrator.engine.validate.fmi2_rules_structure import (
    CAPABILITY_FUNCTIONS,
    COMMON_FUNCTIONS,
    INTERFACE_FUNCTIONS,
)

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
    """The Model of a case: RICH_XML's edit, (xml, the binary's bytes) or (xml, {member:
    bytes}) for the archive's other members."""
    xml, files = case if isinstance(case, tuple) else (case, exports(CS_FUNCTIONS))
    files = files if isinstance(files, dict) else {BINARY: files}
    model = parse_model_description(xml)
    model.members = ["modelDescription.xml", *files]
    model.archive = files.get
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


# -- every other finding of each rule: one failing case per message a rule can give --------
#
# The boundary cases above pin each rule's threshold; these reach each of its other
# branches (an index that is no variable, a list that lacks an entry, a source FMU, ...),
# each a one-place edit of RICH_XML flagged by exactly its rule, and the passing case
# beside it where there is a near one. A case with a dict is the archive's other members.

MODE = '<Enumeration declaredType="Mode" start="1"/>'
GUID = 'guid="{3f1d2f8e-52c4-4c1e-9d53-6c2b1f0e0a11}" '
TYPE_A = '<Real unit="m/s2" nominal="10" min="0"/>'  # the SimpleType Acceleration
TIME = 'variability="continuous"><Real unit="s"/>'
LAST_DERIVATIVE = '<Unknown index="5" dependencies=""/>\n    </Derivatives>'
G2_INITIAL = '<Unknown index="13" dependencies="6"/>'
SOURCES = edit((CS, '<CoSimulation modelIdentifier="faulty" '
                    'canHandleVariableCommunicationStepSize="true"><SourceFiles>'
                    '<File name="faulty.c"/></SourceFiles></CoSimulation>'))
C_SOURCE = {"sources/faulty.c": b"/* the model */"}


def cs_with(attrs, *flags):
    """RICH_XML whose CoSimulation element has ``attrs`` too, with a binary exporting the
    functions ``flags`` add."""
    extra = [fn for flag in flags for fn in {**CAPABILITY_FUNCTIONS,
                                             "maxOutputDerivativeOrder": (
                                                 "fmi2GetRealOutputDerivatives",)}[flag]]
    return (edit((CS, CS.replace("/>", f" {attrs}/>"))), exports(CS_FUNCTIONS + extra))


def added(variables):
    """RICH_XML with ``variables`` (ScalarVariable elements) after its last one."""
    return edit(("</ModelVariables>", variables + "</ModelVariables>"))


def real(name, vr, start=None, variability=None):
    var = f' variability="{variability}"' if variability else ""
    st = f' start="{start}"' if start is not None else ""
    return (f'<ScalarVariable name="{name}" valueReference="{vr}"{var}><Real{st}/>'
            '</ScalarVariable>')


BRANCHES = {
    "fmi2-guid": ([], [("no guid", edit((GUID, "")))]),
    "fmi2-naming": (
        [("no convention (flat by default) and any name", edit(
            ('\n  variableNamingConvention="structured"', ""),
            ('name="wheel[1].angle"', 'name="2 wheels!"')))],
        [("an empty name", edit(('name="e" ', 'name="" ')))]),
    "fmi2-value-reference": (
        [("blanks around the number", edit(('name="e" valueReference="6"',
                                            'name="e" valueReference=" 6 "')))],
        [("none", edit(('<ScalarVariable name="e" valueReference="6" ',
                        '<ScalarVariable name="e" ')))]),
    "fmi2-causality-variability": ([], [
        ("an unknown causality", edit(('causality="parameter" variability="tunable"',
                                       'causality="Parameter" variability="tunable"'))),
        ("an unknown variability", edit(('causality="parameter" variability="tunable"',
                                         'causality="parameter" variability="Tunable"')))]),
    "fmi2-continuous-real": ([], [
        ("an Integer without a variability (continuous by default)",
         edit(('variability="discrete"><Integer/>', '><Integer/>')))]),
    "fmi2-initial": ([], [
        ("an input with an initial", edit(('causality="input" variability="discrete">',
                                           'causality="input" variability="discrete" '
                                           'initial="exact">')))]),
    "fmi2-start": ([], [
        ("initial=exact without one", edit(('<Real start="1" unit="m" displayUnit="mm"/>',
                                            '<Real unit="m" displayUnit="mm"/>'))),
        ("an input without one", edit(('<Enumeration declaredType="Mode" start="1"/>',
                                       '<Enumeration declaredType="Mode"/>'))),
        ("the independent variable with one", edit((TIME, TIME.replace('"s"', '"s" start="0"'
                                                                       ))))]),
    "fmi2-min-max": ([], [
        ("an Enumeration's min above its max", edit((MODE, MODE.replace("/>", ' min="2" max="1"/>')
                                                     ))),
        ("max below the type's min after a Boolean", edit(
            ('variability="fixed"><Real declaredType="Acceleration"/>',
             'variability="fixed"><Real declaredType="Acceleration" max="-1"/>')))]),
    "fmi2-start-range": (
        [("a start that does not parse (left to the FMU)", edit(
            (E, '<Real start="abc" min="0.5" max="1"/>')))],
        [("start beside a one-point range (min == max)", edit(
            (E, '<Real start="0.8" min="0.7" max="0.7"/>'))),
         ("a start that does not parse, then one above max", edit(
             (E, '<Real start="abc" min="0.5" max="1"/>'),
             (MODE, MODE.replace('start="1"/>', 'start="2" max="1"/>'))))]),
    "fmi2-nominal": ([("a type's nominal below 1", edit(('nominal="10"', 'nominal="0.5"')))], []),
    "fmi2-unit": ([], [
        ("a type's unit undefined", edit((TYPE_A, TYPE_A.replace("m/s2", "m/s3")))),
        ("an undefined unit with a display unit (no display-unit finding)", edit(
            (E, '<Real start="0.7" min="0.5" max="1" unit="S" displayUnit="mm"/>')))]),
    "fmi2-display-unit": (
        [("a display unit of the declared type's unit", edit(
            (TYPE_A, TYPE_A.replace("m/s2", "m")),
            (G, G.replace("/>", ' displayUnit="mm"/>'))))],
        [("a type's display unit undefined", edit(
            (TYPE_A, TYPE_A.replace("/>", ' displayUnit="mm"/>')))),
         ("a display unit not of the declared type's unit", edit(
             (G, G.replace("/>", ' displayUnit="mm"/>'))))]),
    "fmi2-declared-type": ([], [
        ("an undefined type", edit(('declaredType="Mode"', 'declaredType="Modes"'))),
        ("an Enumeration without one", edit(('<Enumeration declaredType="Mode" start="1"/>',
                                             '<Enumeration start="1"/>')))]),
    "fmi2-alias": (
        [("an alias without a unit beside one with a unit", edit(
            ('causality="output">\n      <Real unit="m"/>', 'causality="output">\n      <Real/>'))),
         ("constant aliases of one value written two ways (1, 1.0)", added(
             real("c1", 20, "1", "constant") + real("c2", 20, "1.0", "constant"))),
         ("Boolean constant aliases false and 0", added(
             '<ScalarVariable name="b1" valueReference="20" variability="constant">'
             '<Boolean start="false"/></ScalarVariable>'
             '<ScalarVariable name="b2" valueReference="20" variability="constant">'
             '<Boolean start="0"/></ScalarVariable>')),
         ("Boolean constant aliases true and 1", added(
             '<ScalarVariable name="b1" valueReference="20" variability="constant">'
             '<Boolean start="true"/></ScalarVariable>'
             '<ScalarVariable name="b2" valueReference="20" variability="constant">'
             '<Boolean start="1"/></ScalarVariable>'))],
        [("a constant aliasing a variable", added(real("c", 7, "0", "constant"))),
         ("aliases of two units, one from the declared type", added(
             '<ScalarVariable name="g_alias" valueReference="5"><Real unit="m"/>'
             '</ScalarVariable>')),
         ("constant aliases of two values", added(real("c1", 20, "1", "constant")
                                                   + real("c2", 20, "2", "constant"))),
         ("Integer constant aliases 2^53 and 2^53 + 1 (compared as integers)", added(
             '<ScalarVariable name="i1" valueReference="20" variability="constant">'
             '<Integer start="9007199254740992"/></ScalarVariable>'
             '<ScalarVariable name="i2" valueReference="20" variability="constant">'
             '<Integer start="9007199254740993"/></ScalarVariable>')),
         ("String constant aliases of two values", added(
             '<ScalarVariable name="s1" valueReference="20" variability="constant">'
             '<String start="a"/></ScalarVariable>'
             '<ScalarVariable name="s2" valueReference="20" variability="constant">'
             '<String start="b"/></ScalarVariable>')),
         ("an alias of the independent variable", added(real("t_alias", 0)))]),
    "fmi2-outputs": ([], [
        ("a parameter listed", edit((BOUNCES, BOUNCES.replace(
            "</Outputs>", '<Unknown index="6"/></Outputs>')))),
        ("an output missing", edit(('<Unknown index="8" dependencies=""/>', ""))),
        ("an index that is no variable", edit((BOUNCES, BOUNCES.replace(
            "</Outputs>", '<Unknown index="14"/></Outputs>'))))]),
    "fmi2-derivative": ([], [
        ("a derivative attribute on an Integer", edit(
            ('variability="discrete"><Integer/>', 'variability="discrete"><Integer '
                                                  'derivative="2"/>'))),
        ("the derivative of an Integer", edit(('derivative="2"', 'derivative="10"'))),
        ("a Derivatives index that is no variable", edit(
            (LAST_DERIVATIVE, LAST_DERIVATIVE.replace("</", '<Unknown index="99"/></')))),
        ("a variable without a derivative attribute in Derivatives", edit(
            (LAST_DERIVATIVE, LAST_DERIVATIVE.replace("</", '<Unknown index="2"/></')))),
        ("one listed twice in Derivatives", edit(
            (LAST_DERIVATIVE, LAST_DERIVATIVE.replace("</", '<Unknown index="5"/></'))))]),
    "fmi2-initial-unknowns": ([], [
        ("a calculatedParameter missing", edit((G2_INITIAL, ""))),
        ("a parameter listed", edit(('<Unknown index="8" dependencies="2"/>',
                                     '<Unknown index="6"/><Unknown index="8" '
                                     'dependencies="2"/>'))),
        ("an index that is no variable", edit((G2_INITIAL, G2_INITIAL
                                               + '<Unknown index="14"/>'))),
        ("an index that is no variable, and a calculatedParameter missing", edit(
            (G2_INITIAL, '<Unknown index="14"/>'))),
        ("a parameter listed instead of a calculatedParameter", edit(
            (G2_INITIAL, ""), ('<Unknown index="8" dependencies="2"/>',
                               '<Unknown index="6"/><Unknown index="8" dependencies="2"/>'))),
        ("a parameter listed twice", edit(('<Unknown index="8" dependencies="2"/>',
                                           '<Unknown index="6"/><Unknown index="6"/>'
                                           '<Unknown index="8" dependencies="2"/>')))]),
    "fmi2-dependencies": ([], [
        ("an output on a parameter (not a Known of Outputs)", edit(
            (BOUNCES, '<Unknown index="10" dependencies="6"/>\n    </Outputs>'))),
        ("an initial unknown on an approx variable", edit(
            (G2_INITIAL, '<Unknown index="13" dependencies="11"/>'))),
        ("a repeated index after an unknown without dependencies", edit(
            ('<Unknown index="2" dependencies=""/>', '<Unknown index="2"/>'),
            (BOUNCES, '<Unknown index="10" dependencies="9 9"/>\n    </Outputs>'))),
        ("two indices that are no variable, then a repeated index", edit(
            ('<Unknown index="8" dependencies=""/>', '<Unknown index="8" dependencies="0 14"/>'),
            (BOUNCES, '<Unknown index="10" dependencies="9 9"/>\n    </Outputs>')))]),
    "fmi2-dependencies-kind": ([], [
        ("kinds without dependencies", edit(('<Unknown index="4" dependencies=""/>',
                                             '<Unknown index="4" dependenciesKind="dependent"/>'
                                             ))),
        ("kinds without dependencies, then two unknown kinds", edit(
            ('<Unknown index="4" dependencies=""/>',
             '<Unknown index="4" dependenciesKind="fixed"/>'),
            (BOUNCES, '<Unknown index="10" dependencies="2 9" dependenciesKind="Fixed Dependent"/>'
                      '\n    </Outputs>')))]),
    "fmi2-capabilities": (
        [("canSerializeFMUstate with canGetAndSetFMUstate", cs_with(
            'canGetAndSetFMUstate="true" canSerializeFMUstate="true"', "canGetAndSetFMUstate",
            "canSerializeFMUstate")),
         ("maxOutputDerivativeOrder 2", cs_with('maxOutputDerivativeOrder="2"',
                                                "maxOutputDerivativeOrder"))],
        [("canSerializeFMUstate without canGetAndSetFMUstate", cs_with(
            'canSerializeFMUstate="true"', "canSerializeFMUstate")),
         ("maxOutputDerivativeOrder not a number", cs_with('maxOutputDerivativeOrder="x"',
                                                           "maxOutputDerivativeOrder")),
         ("needs... and provides... flags as yes", cs_with(
             'needsExecutionTool="yes" providesDirectionalDerivative="yes"'))]),
    "fmi2-binaries": (
        [("the sources and no binary", (SOURCES, C_SOURCE)),
         ("a Windows binary", (fmi2_corpus.RICH_XML, {
             "binaries/win64/faulty.dll": exports(CS_FUNCTIONS)}))],
        [("no binary and no sources", (fmi2_corpus.RICH_XML, {})),
         ("a binary one folder too deep", (fmi2_corpus.RICH_XML, {
             "binaries/linux64/extra/faulty.so": exports(CS_FUNCTIONS)})),
         ("a binary of another name", (fmi2_corpus.RICH_XML, {
             "binaries/linux64/other.so": exports(CS_FUNCTIONS)})),
         ("listed sources missing, and no binary", (SOURCES, {})),
         ("four functions missing (all named)", (fmi2_corpus.RICH_XML,
                                                 exports(CS_FUNCTIONS[:-4]))),
         ("five functions missing (four named)", (fmi2_corpus.RICH_XML,
                                                   exports(CS_FUNCTIONS[:-5])))]),
}
for _rule, (_passing, _failing) in BRANCHES.items():
    EDGES[_rule][0].extend(_passing)
    EDGES[_rule][1].extend(_failing)

# defects that break more than one rule (the others follow from the first)
TOGETHER = {
    "an Integer independent variable": edit((TIME, 'variability="continuous"><Integer/>')),
    "an unknown dependenciesKind at an index that is no variable": edit((BOUNCES, BOUNCES.replace(
        "</Outputs>", '<Unknown index="14" dependencies="1" dependenciesKind="Dependent"/>'
                      "</Outputs>"))),
    "no modelIdentifier": edit(('modelIdentifier="faulty" ', "")),
    "a start missing after a variable the table does not allow": edit(
        ('causality="parameter" variability="tunable"',
         'causality="Parameter" variability="tunable"'),
        (MODE, '<Enumeration declaredType="Mode"/>')),
    "a start above max after an inverted range": edit(
        (E, '<Real start="0.7" min="0.7000000001" max="0.7"/>'),
        (MODE, MODE.replace('start="1"/>', 'start="2" max="1"/>'))),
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
