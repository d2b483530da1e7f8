"""The in-process reference runner: plant and controller cores in the loop of Chapter 3.

No FMI is involved. At each communication point t_k = t0 + k h the controller
samples the plant's outputs at t_k and its command drives the plant over
[t_k, t_k+1] (Gauss-Seidel order, controller first: no coupling delay). The
recorded row at t_k holds the plant's outputs at t_k and the controller's
outputs from the sample that produced the force applied over the step ending at
t_k (at t0, the reset values). The FMU master records the same.
"""

import numpy as np

from controller_fmu.core import ControllerOutput, ControllerParams, HapticController
from plant_fmu.core import PlantOutputs, PlantParams, TableHumanPlant

from ..engine.errors import ConfigError
from ..engine.grid import too_many_steps
from .controllers import controller_switches
from .errors import translate_core_errors
from .parameters import by_component

LIMITS = ("the in-process runner steps the Python cores directly (the shipped system, "
          "Gauss-Seidel order, no FMUs, no SSP export)")


def check_supported(given, error=ConfigError):
    """Refuse what the in-process runner cannot do; ``given``: {option name: given?}, the
    names as the caller's user knows them (``--fmu``, ``fmus``, ``[fmus]``)."""
    bad = [name for name, is_given in given.items() if is_given]
    if bad:
        raise error(f"{LIMITS}: drop {', '.join(bad)}, or run the FMUs")


COLUMNS = (["time"] + [f"plant.{n}" for n in PlantOutputs._fields]
           + [f"controller.{n}" for n in ControllerOutput._fields])


@translate_core_errors
def build_cores(scenario, controller, seed, params=None):
    """(plant, controller) cores for a named controller, a scenario and C.V parameters."""
    grouped = by_component(params)
    plant_values = {"scenario": scenario, "seed": seed, **grouped["plant"]}
    ctrl_values = {**controller_switches(controller), **grouped["controller"]}
    plant = TableHumanPlant(PlantParams.from_mapping(plant_values))
    ctrl = HapticController(ControllerParams.from_mapping(ctrl_values))
    return plant, ctrl


def core_step(ctrl, step=None):
    """The step of an in-process loop: the controller period Ts (``step`` must be it)."""
    h = ctrl.params.Ts if step is None else float(step)
    if abs(h - ctrl.params.Ts) > 1e-12:
        raise ConfigError(f"the in-process runner steps at the controller period "
                          f"Ts = {ctrl.params.Ts} s; got step {h} s")
    return h


def n_steps(duration, step):
    """Number of communication steps covering ``duration`` (drift-free t_k = k h)."""
    if not step > 0.0:
        raise ConfigError(f"communication step must be > 0, got {step!r}")
    n = int(round(duration / step))
    if too_many_steps(n, step):
        raise ConfigError(too_many_steps(n, step))
    if n < 1:
        raise ConfigError(f"duration {duration} s is shorter than one step of {step} s")
    return n


@translate_core_errors
def run_in_process(scenario="scenario1", controller="VIC+IFC", seed=0, params=None, step=None):
    """Run one closed-loop simulation without FMI; returns a time-series DataFrame.

    ``step`` defaults to the controller's period Ts, the only step the core
    loop supports (the FMUs handle other communication steps).
    """
    plant, ctrl = build_cores(scenario, controller, seed, params)
    h = core_step(ctrl, step)
    n = n_steps(plant.scenario.duration, h)
    data = np.empty((n + 1, len(COLUMNS)))
    data[0] = (0.0, *plant.outputs, *ctrl.last)
    for k in range(n):
        t = k * h
        p_out = plant.outputs
        c_out = ctrl.step(p_out.v_meas, p_out.F_r_meas)
        plant.step(t, h, c_out.F_r_cmd)
        data[k + 1] = ((k + 1) * h, *plant.outputs, *c_out)
    import pandas as pd  # here: a run of the FMUs, which imports this module, needs none

    return pd.DataFrame(data, columns=COLUMNS)
