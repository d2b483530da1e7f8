"""Helpers for the FMU tests: one FMI instance driven through fmpy's FMU2Slave.

Not a mock: every call goes through the FMU's binary. Calls return the FMI status
(0 ok, 2 discard, 3 error, 4 fatal) instead of raising, and the FMU's log messages
are collected in ``messages`` as (status, category, text).
"""

import atexit
import itertools
import shutil

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

from orchestrator.engine.validate.runtime_smoke import fmi2_callbacks
from orchestrator.study.controllers import controller_switches

OK, DISCARD, ERROR, FATAL = 0, 2, 3, 4
_unzipped = {}
_names = itertools.count()


def unzipped(path):
    """Extract an FMU once per test process (removed at exit, or by :func:`cleanup`)."""
    if path not in _unzipped:
        if not _unzipped:
            atexit.register(cleanup)
        _unzipped[path] = extract(path)
    return _unzipped[path]


def cleanup():
    """Remove the extractions made so far (they are made again when next needed)."""
    for folder in _unzipped.values():
        shutil.rmtree(folder, ignore_errors=True)
    _unzipped.clear()


class Instance:
    def __init__(self, path, name="instance"):
        name = f"{name}#{next(_names)}"  # unique: log messages are routed by instance name
        self.md = read_model_description(path)
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.outputs = [v.name for v in self.md.modelVariables if v.causality == "output"]
        self.messages = []
        self._callbacks = fmi2_callbacks(self.messages, name)
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=unzipped(path),
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=name)
        self.fmu.instantiate(callbacks=self._callbacks, loggingOn=True)

    def call(self, function, *args):
        """Status of an FMI call (fmpy raises for statuses above warning)."""
        try:
            getattr(self.fmu, function)(*args)
        except FMICallException as exc:
            return exc.status
        return OK

    def set(self, **values):
        """Set variables by name; returns the worst status."""
        status = OK
        for name, value in values.items():
            var = self.variables[name]
            setter = {"Real": "setReal", "Integer": "setInteger", "Boolean": "setBoolean",
                      "String": "setString"}[var.type]
            status = max(status, self.call(setter, [var.valueReference], [value]))
        return status

    def get(self, *names):
        values = []
        for name in names:
            var = self.variables[name]
            getter = {"Real": self.fmu.getReal, "Integer": self.fmu.getInteger,
                      "Boolean": self.fmu.getBoolean, "String": self.fmu.getString}[var.type]
            value = getter([var.valueReference])[0]
            values.append(value.decode("utf-8") if isinstance(value, bytes) else value)
        return values

    def get_outputs(self):
        return self.fmu.getReal([self.variables[n].valueReference for n in self.outputs])

    def initialize(self, start_time=0.0, **params):
        status = self.set(**params)
        status = max(status, self.call("setupExperiment", None, start_time))
        status = max(status, self.call("enterInitializationMode"))
        return max(status, self.call("exitInitializationMode"))

    def step(self, t, h):
        return self.call("doStep", t, h)

    def errors(self):
        """Texts of the messages logged with status error or worse."""
        return [text for status, _, text in self.messages if status >= ERROR]

    def free(self):
        self.fmu.fmi2Terminate(self.fmu.component)
        self.fmu.fmi2FreeInstance(self.fmu.component)


def closed_loop(plant, controller, n, h=0.01, k0=0):
    """The Gauss-Seidel loop of ``run_in_process`` through two initialised instances.

    Steps k0 .. k0+n-1; returns an array of rows (time, plant outputs, controller
    outputs) from t = k0 h on, like the in-process runner's DataFrame.
    """
    p_vr = [plant.variables[n].valueReference for n in plant.outputs]
    c_vr = [controller.variables[n].valueReference for n in controller.outputs]
    v_meas, f_meas = plant.outputs.index("v_meas"), plant.outputs.index("F_r_meas")
    in_vr = [controller.variables["v_meas"].valueReference,
             controller.variables["F_r_meas"].valueReference]
    f_r = [plant.variables["F_r"].valueReference]
    rows = [[k0 * h] + plant.fmu.getReal(p_vr) + controller.fmu.getReal(c_vr)]
    for k in range(k0, k0 + n):
        t = k * h
        p_out = plant.fmu.getReal(p_vr)
        controller.fmu.setReal(in_vr, [p_out[v_meas], p_out[f_meas]])
        controller.fmu.doStep(t, h)
        c_out = controller.fmu.getReal(c_vr)
        plant.fmu.setReal(f_r, [c_out[0]])
        plant.fmu.doStep(t, h)
        rows.append([(k + 1) * h] + plant.fmu.getReal(p_vr) + c_out)
    return np.array(rows)


def loop_instances(fmus, controller="VIC+IFC", scenario="scenario1", seed=0, name=""):
    """An initialised (plant, controller) pair for a named controller."""
    plant = Instance(fmus["plant"], f"plant{name}")
    ctrl = Instance(fmus["controller"], f"controller{name}")
    assert plant.initialize(scenario=scenario, seed=seed) == OK, plant.errors()
    assert ctrl.initialize(**controller_switches(controller)) == OK, ctrl.errors()
    return plant, ctrl
