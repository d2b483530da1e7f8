"""The planar in-process runner: the planar cores in the loop of the 1D runner.

The same loop and recording as ``orchestrator.study.inprocess``: at t_k = k h the
controller samples the plant's outputs at t_k and its command drives the plant over
[t_k, t_k+1] (Gauss-Seidel, controller first); the row at t_k holds the plant's
outputs at t_k and the controller's outputs of the sample that produced the force
applied over the step ending at t_k.
"""

import numpy as np
import pandas as pd

from controller_fmu.core.planar import (
    STRATEGIES,
    PlanarController,
    PlanarControllerOutput,
    PlanarControllerParams,
)
from plant_fmu.core.planar import PlanarPlantOutputs, PlanarPlantParams, PlanarTablePlant

from ...engine.errors import ConfigError
from ..controllers import controller_switches
from ..errors import translate_core_errors
from ..inprocess import core_step, n_steps
from ..parameters import by_component

COLUMNS = (["time"] + [f"plant.{n}" for n in PlanarPlantOutputs._fields]
           + [f"controller.{n}" for n in PlanarControllerOutput._fields])
DEFAULT_CONTROLLER = "VIC+IFC"  # the thesis's full controller in every channel


def check_strategy(strategy):
    if strategy not in STRATEGIES:
        raise ConfigError(f"unknown planar strategy {strategy!r}; choose one of "
                          f"{', '.join(STRATEGIES)}")
    return strategy


@translate_core_errors
def build_planar_cores(scenario, strategy, seed, params=None, controller=DEFAULT_CONTROLLER):
    """(plant, controller) planar cores for a strategy, a 1D controller name and a scenario."""
    grouped = by_component(params)
    plant_values = {"scenario": scenario, "seed": seed, **grouped["plant"]}
    ctrl_values = {"strategy": check_strategy(strategy), **controller_switches(controller),
                   **grouped["controller"]}
    plant = PlanarTablePlant(PlanarPlantParams.from_mapping(plant_values))
    ctrl = PlanarController(PlanarControllerParams.from_mapping(ctrl_values))
    return plant, ctrl


@translate_core_errors
def run_planar_in_process(scenario="straight", strategy="per-axis", seed=0, params=None,
                          controller=DEFAULT_CONTROLLER, step=None):
    """Run one planar closed loop without FMI; returns a time-series DataFrame."""
    plant, ctrl = build_planar_cores(scenario, strategy, seed, params, controller)
    h = core_step(ctrl, step)
    n = n_steps(plant.scenario.duration, h)
    data = np.empty((n + 1, len(COLUMNS)))
    data[0] = (0.0, *plant.outputs, *ctrl.last)
    for k in range(n):
        o = plant.outputs
        c = ctrl.step(o.theta_meas, o.vr_e_meas, o.vr_n_meas, o.omega_meas, o.F_r_e_meas,
                      o.F_r_n_meas, o.tau_r_meas)
        plant.step(k * h, h, c.F_r_x, c.F_r_y, c.tau_r)
        data[k + 1] = ((k + 1) * h, *plant.outputs, *c)
    return pd.DataFrame(data, columns=COLUMNS)
