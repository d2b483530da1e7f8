"""Hostile inputs for the security and reliability tests (docs/security.md).

- ``fault_fmu()``: a C FMU compiled here (``security_fault_fmu.c``) that stands in
  for the controller of the default system: inputs ``v_meas``, ``F_r_meas``, output
  ``F_r_cmd = gain * v_meas``, the two Boolean switches (so every controller name
  binds) and the fault parameters ``fault`` (Integer, ``FAULTS``) and
  ``fault_step`` (Integer k: the fault starts in the k-th fmi2DoStep, at
  t = (k - 1) h): fmi2Error, NaN output, a sleep in C (``sleep_s``), a segfault; or
  an abort() in fmi2ExitInitializationMode. ``fault_fmu(5)``: a binary that segfaults in
  its first step with no parameter set.
  Its fmi2Instantiate refuses any GUID but its own.
- ``python_fault_fmu()``: the same stand-in as a pythonfmu FMU whose do_step raises
  a Python exception at step ``fault_step`` when ``fault`` = 3.
- ``fault_system(tmp_path, plant_fmu, controller_fmu)``: an SSD of a fault FMU
  driving the real plant, wired like the default system.
- ``zip_with(path, members)``: a zip archive with arbitrary member names, modes and
  data (``../`` and absolute names included), for the archive attacks.
- ``edited(src, name, ...)``: a copy of an FMU with its modelDescription.xml edited
  and members added or removed.
"""

import subprocess
import zipfile
from pathlib import Path

import master_fmus as mf
from tools import compiler

FAULTS = {"none": 0, "error": 1, "nan": 2, "exception": 3, "sleep": 4, "segfault": 5,
          "abort-at-init": 6}
FAULT_C = Path(__file__).with_name("security_fault_fmu.c")
FAULT_GUID = "{5ec0f1a7-0000-4000-8000-00000000fa17}"

FAULT_XML = f'''<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="fault" guid="{FAULT_GUID}"
  generationTool="phri-cosim tests" variableNamingConvention="flat"
  numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="fault" canHandleVariableCommunicationStepSize="true"/>
  <DefaultExperiment stepSize="0.01"/>
  <ModelVariables>
    <ScalarVariable name="gain" valueReference="0" causality="parameter"
      variability="tunable"><Real start="20"/></ScalarVariable>
    <ScalarVariable name="sleep_s" valueReference="1" causality="parameter"
      variability="tunable"><Real start="3600"/></ScalarVariable>
    <ScalarVariable name="v_meas" valueReference="2" causality="input">
      <Real start="0" unit="m/s"/></ScalarVariable>
    <ScalarVariable name="F_r_meas" valueReference="3" causality="input">
      <Real start="0" unit="N"/></ScalarVariable>
    <ScalarVariable name="F_r_cmd" valueReference="4" causality="output"
      variability="discrete" initial="exact"><Real start="0" unit="N"/></ScalarVariable>
    <ScalarVariable name="fault" valueReference="5" causality="parameter"
      variability="tunable"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="fault_step" valueReference="6" causality="parameter"
      variability="tunable"><Integer start="1"/></ScalarVariable>
    <ScalarVariable name="variable_impedance" valueReference="7" causality="parameter"
      variability="tunable"><Boolean start="true"/></ScalarVariable>
    <ScalarVariable name="internal_force_control" valueReference="8" causality="parameter"
      variability="tunable"><Boolean start="true"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="5" dependencies=""/></Outputs>
  </ModelStructure>
</fmiModelDescription>
'''


@mf.built_once
def fault_fmu(default_fault=0):
    """The C fault controller (compiled once per test process with the system compiler);
    ``default_fault``: a ``FAULTS`` value the binary starts with, without any parameter
    set (the XML's start of ``fault`` says 0 all the same)."""
    import fmpy

    d = mf.root() / "security"
    d.mkdir(exist_ok=True)
    tag = f"_{default_fault}" if default_fault else ""
    so = d / f"fault{tag}.so"
    include = Path(fmpy.__file__).parent / "c-code"
    subprocess.run([compiler() or "cc", "-shared", "-fPIC", "-O1", f"-I{include}",
                    f"-DFAULT_DEFAULT={int(default_fault)}", str(FAULT_C), "-o", str(so),
                    "-lm"], check=True, capture_output=True)
    dst = d / f"fault{tag}.fmu"
    with zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("modelDescription.xml", FAULT_XML)
        zf.write(so, "binaries/linux64/fault.so")
    return dst


PYTHON_FAULT = '''
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real


class {name}(Fmi2Slave):
    author = "phri-cosim tests"
    description = "velocity assist F_r_cmd = gain * v_meas; fault 3 raises in do_step"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.gain = 20.0
        self.fault = 0
        self.fault_step = 1
        self.variable_impedance = True
        self.internal_force_control = True
        self.v_meas = 0.0
        self.F_r_meas = 0.0
        self.F_r_cmd = 0.0
        self.steps = 0
        self.register_variable(Real("gain", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.tunable))
        for name in ("fault", "fault_step"):
            self.register_variable(Integer(name, causality=Fmi2Causality.parameter,
                                           variability=Fmi2Variability.tunable))
        for name in ("variable_impedance", "internal_force_control"):
            self.register_variable(Boolean(name, causality=Fmi2Causality.parameter,
                                           variability=Fmi2Variability.tunable))
        self.register_variable(Real("v_meas", causality=Fmi2Causality.input))
        self.register_variable(Real("F_r_meas", causality=Fmi2Causality.input))
        self.register_variable(Real("F_r_cmd", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        self.steps += 1
        if self.fault == 3 and self.steps >= self.fault_step:
            raise RuntimeError("fault: injected Python exception at step %d" % self.steps)
        self.F_r_cmd = self.gain * self.v_meas
        return True
'''


@mf.built_once
def python_fault_fmu():
    """The pythonfmu stand-in whose do_step raises (built once per test process)."""
    return mf.build_pythonfmu(PYTHON_FAULT.format(name="sec_python_fault"), "sec_python_fault")


def fault_system(tmp_path, plant_fmu, controller_fmu=None, name="fault_system.ssd", stop=1.0):
    """The default system's wiring with a fault controller: an SSD file path."""
    return mf.write_ssd(
        tmp_path, name=name, stop=stop, step=0.01,
        components={"plant": Path(plant_fmu).resolve(),
                    "controller": Path(controller_fmu or fault_fmu()).resolve()},
        connections=[("controller.F_r_cmd", "plant.F_r"), ("plant.v_meas", "controller.v_meas"),
                     ("plant.F_r_meas", "controller.F_r_meas")])


def zip_with(path, members, compression=zipfile.ZIP_DEFLATED):
    """``members``: [(name, data)] or [(name, data, unix mode)], names written as given."""
    path = Path(path)
    with zipfile.ZipFile(path, "w", compression) as zf:
        for m in members:
            name, data = m[0], m[1]
            info = zipfile.ZipInfo(name)
            info.external_attr = (m[2] if len(m) > 2 else 0o100644) << 16
            info.compress_type = compression
            zf.writestr(info, data)
    return path


def edited(src, name, edit_xml=None, add=None, drop=()):
    """A copy of FMU ``src``: modelDescription.xml through ``edit_xml``, members added
    (``add``: [(name, data)]) or dropped (names starting with an entry of ``drop``)."""
    dst = mf.root() / "security" / f"{name}.fmu"
    dst.parent.mkdir(exist_ok=True)
    members = []
    with zipfile.ZipFile(src) as zin:
        for info in zin.infolist():
            if any(info.filename.startswith(d) for d in drop):
                continue
            data = zin.read(info)
            if info.filename == "modelDescription.xml" and edit_xml is not None:
                data = edit_xml(data.decode()).encode()
            members.append((info.filename, data, info.external_attr >> 16 or 0o100644))
    return zip_with(dst, members + [(n, d) for n, d in (add or [])])
