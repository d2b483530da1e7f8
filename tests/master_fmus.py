"""Small real FMUs for the master's tests (built once per test process into a temp dir).

- ``gain_fmu()``: pythonfmu, y = k u (parameter k, input u, output y).
- ``integrator_fmu()``: pythonfmu, x' = u (output x, no direct feedthrough declared).
- ``variant(src, name, edit_xml=None, drop=(), add=None)``: a copy of an FMU with its
  modelDescription.xml edited or members removed/added (FMI version, platform binary,
  dependencies, units ... for the pre-flight tests).
- ``faulty_fmu(call, status, time)``: a C FMU compiled with the system compiler from
  fmpy's FMI 2.0 headers. It is a gain like ``gain_fmu`` that returns ``status``
  (2 discard, 3 error, 4 fatal) from ``call`` once t >= ``time``, after logging
  "faulty: injected ..." through the FMI logger. The failure is configured by
  ``resources/fail.txt`` inside the FMU, read at fmi2Instantiate; the source is
  ``master_fmus_faulty.c`` beside this file.
"""

import atexit
import functools
import re
import shutil
import subprocess
import sys
import tempfile
import textwrap
import zipfile
from pathlib import Path

from tools import compiler

_ROOT = None
_BUILT = []  # the caches of the builders below: cleared with the folder they point into


def built_once(builder):
    """``functools.cache`` for a builder of files under :func:`root`: :func:`cleanup`
    clears it, so that a second test session in the same process (mutmut runs several)
    builds again instead of returning paths into a removed folder."""
    cached = functools.cache(builder)
    _BUILT.append(cached)
    return cached


def root():
    """The folder of this process's test FMUs, removed at exit (or by :func:`cleanup`)."""
    global _ROOT
    if _ROOT is None:
        _ROOT = Path(tempfile.mkdtemp(prefix="phri-test-fmus-"))
        atexit.register(cleanup)
    return _ROOT


def cleanup():
    """Remove the test FMUs built so far; the next :func:`root` starts a new folder."""
    global _ROOT
    if _ROOT is not None:
        shutil.rmtree(_ROOT, ignore_errors=True)
        _ROOT = None
    for cached in _BUILT:
        cached.cache_clear()


def build_pythonfmu(source, class_name):
    """Build the pythonfmu slave ``class_name`` from ``source`` text; returns the .fmu path."""
    d = root() / class_name
    d.mkdir(exist_ok=True)
    script = d / f"{class_name}.py"
    script.write_text(textwrap.dedent(source))
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", str(d)],
                   check=True, capture_output=True)
    return d / f"{class_name}.fmu"


GAIN = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class {name}(Fmi2Slave):
    author = "phri-cosim tests"
    description = "y = k u"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.k = 2.0
        self.u = 0.0
        self.y = 0.0
        self.register_variable(Real("k", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.tunable))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def exit_initialization_mode(self):
        self.y = self.k * self.u

    def do_step(self, current_time, step_size):
        self.y = self.k * self.u
        return True
'''

INTEGRATOR = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class {name}(Fmi2Slave):
    author = "phri-cosim tests"
    description = "x' = u, exact for a held input"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.x0 = 0.0
        self.u = 0.0
        self.x = 0.0
        self.register_variable(Real("x0", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("x", causality=Fmi2Causality.output))

    def exit_initialization_mode(self):
        self.x = self.x0

    def do_step(self, current_time, step_size):
        self.x += self.u * step_size
        return True
'''


LIVE_GAIN = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class {name}(Fmi2Slave):
    author = "phri-cosim tests"
    description = "y = k u, computed whenever y is read (also in initialisation mode)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.k = 2.0
        self.u = 0.0
        self.register_variable(Real("k", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.tunable))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output,
                                    getter=lambda: self.k * self.u))

    def do_step(self, current_time, step_size):
        return True
'''


@built_once
def live_gain_fmu():
    """y = k u evaluated on every read, with y's dependency on u declared."""
    built = build_pythonfmu(LIVE_GAIN.format(name="mw_live_gain"), "mw_live_gain")
    return variant(built, "live_gain", edit_xml=lambda x: set_dependencies(x, {"y": ["u"]}))


@built_once
def gain_fmu():
    return build_pythonfmu(GAIN.format(name="mw_gain"), "mw_gain")


@built_once
def integrator_fmu():
    return build_pythonfmu(INTEGRATOR.format(name="mw_integrator"), "mw_integrator")


def set_dependencies(xml, deps):
    """Give ``<Outputs><Unknown index=...>`` the ``dependencies`` attribute: ``deps`` maps
    an output name to the names of the inputs it depends on ([] = none)."""
    names = re.findall(r'<ScalarVariable name="([^"]+)"', xml)
    index = {n: i + 1 for i, n in enumerate(names)}
    for out, inputs in deps.items():
        attr = " ".join(str(index[i]) for i in inputs)
        xml = re.sub(rf'<Unknown index="{index[out]}"\s*/>',
                     f'<Unknown index="{index[out]}" dependencies="{attr}"/>', xml)
    return xml


def variant(src, name, edit_xml=None, drop=(), add=None):
    """A copy of FMU ``src`` as ``name``.fmu with edits (see the module docstring)."""
    dst = root() / "variants" / f"{name}.fmu"
    dst.parent.mkdir(exist_ok=True)
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            if any(info.filename.startswith(d) for d in drop):
                continue
            data = zin.read(info)
            if info.filename == "modelDescription.xml" and edit_xml is not None:
                data = edit_xml(data.decode()).encode()
            zout.writestr(info, data)
        for member, data in (add or {}).items():
            zout.writestr(member, data)
    return dst


FAULTY_C = Path(__file__).with_name("master_fmus_faulty.c")


FAULTY_XML = '''<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="faulty"
  guid="{8c4e810f-3df3-4a00-8276-176fa3c9f000}" generationTool="phri-cosim tests"
  variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="faulty" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
    <ScalarVariable name="k" valueReference="0" causality="parameter" variability="tunable">
      <Real start="2"/></ScalarVariable>
    <ScalarVariable name="u" valueReference="1" causality="input"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="2" causality="output"><Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="3" dependencies="2"/></Outputs>
  </ModelStructure>
</fmiModelDescription>
'''


@built_once
def _faulty_library():
    import fmpy

    d = root() / "faulty"
    d.mkdir(exist_ok=True)
    src = FAULTY_C
    so = d / "faulty.so"
    include = Path(fmpy.__file__).parent / "c-code"
    subprocess.run([compiler() or "cc", "-shared", "-fPIC", "-O1", f"-I{include}",
                    str(src), "-o", str(so)], check=True, capture_output=True)
    return so


def faulty_fmu(call="", status=3, time=0.0):
    """The faulty gain FMU failing with ``status`` in ``call`` from ``time`` on ('' = never)."""
    so = _faulty_library()
    tag = f"{call or 'none'}_{status}_{time:g}".replace(".", "p")
    dst = root() / "faulty" / f"faulty_{tag}.fmu"
    if not dst.exists():
        with zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("modelDescription.xml", FAULTY_XML)
            zf.write(so, "binaries/linux64/faulty.so")
            zf.writestr("resources/fail.txt", f"{call or 'none'} {status} {time!r}\n")
    return dst


def ssd_text(components, connections, bindings=None, stop=1.0, step=0.1, connectors=None):
    """A bare SSD: ``components`` {name: fmu path}, ``connections`` [(a.x, b.y)],
    ``bindings`` {name: {var: (type, value)}}, ``connectors`` {name: [(var, kind, type,
    unit or None)]}."""
    bindings = bindings or {}
    connectors = connectors or {}
    elems = []
    for name, path in components.items():
        b = ""
        if name in connectors:
            cs = "".join(
                f'<ssd:Connector name="{v}" kind="{k}"><ssc:{t}'
                + (f' unit="{u}"' if u else "") + "/></ssd:Connector>"
                for v, k, t, u in connectors[name])
            b += f"<ssd:Connectors>{cs}</ssd:Connectors>"
        if name in bindings:
            ps = "".join(f'<ssv:Parameter name="{v}"><ssv:{t} value="{val}"/></ssv:Parameter>'
                         for v, (t, val) in bindings[name].items())
            b += ("<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>"
                 f'<ssv:ParameterSet version="1.0" name="{name}_p"><ssv:Parameters>{ps}'
                 "</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues>"
                 "</ssd:ParameterBinding></ssd:ParameterBindings>")
        elems.append(f'<ssd:Component name="{name}" source="{Path(path).as_uri()}">{b}'
                     "</ssd:Component>")
    conns = "".join(
        f'<ssd:Connection startElement="{a.split(".")[0]}" startConnector="{a.split(".")[1]}" '
        f'endElement="{b.split(".")[0]}" endConnector="{b.split(".")[1]}"/>'
        for a, b in connections)
    return f'''<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
  xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
  xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
  xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations" version="1.0" name="test">
  <ssd:System name="test"><ssd:Elements>{"".join(elems)}</ssd:Elements>
  <ssd:Connections>{conns}</ssd:Connections></ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="{stop}"><ssd:Annotations>
  <ssc:Annotation type="com.opensimulationplatform"><osp:Algorithm>
  <osp:FixedStepAlgorithm baseStepSize="{step}"/></osp:Algorithm></ssc:Annotation>
  </ssd:Annotations></ssd:DefaultExperiment>
</ssd:SystemStructureDescription>
'''


def write_ssd(tmp_path, name="system.ssd", **kwargs):
    p = Path(tmp_path) / name
    p.write_text(ssd_text(**kwargs))
    return p
