"""The thesis's premise in numbers: does the human lead? (docs/who-leads.md)

Section 2, after (2.40): "the human operator is the leader and the robot is the
follower. Also, the robot always complies with the human operator." Three conditions
per run, from its time series (``orchestrator.study.leadership``):

- H1, the energy is the human's: the robot's net work over every transport is at most 0;
- H2, the robot follows: the part of its force that copies the human's lags it
  (``leadership.follow_lag``: s > 0, kappa > 0);
- H3, the table does not run ahead of the human's intention: in the accelerate phase its
  lead on the reference is at most the same virtual human's alone (the robot's force
  held at 0) plus ``LEAD_TOL``.
"""

from .inprocess import n_steps
from .leadership import follow_lag_from_timeseries, leadership, leadership_from_timeseries
from .parameters import by_component

CONDITIONS = ("H1", "H2", "H3")
LEAD_TOL = 0.005  # m; 5 mm, a tenth of the smallest scenario's peak error scale


def human_alone(scenario, seed=0, params=None):
    """The leadership measures of the virtual human carrying the table alone (F_r = 0).

    The same plant parameters as the closed loop (``params``' plant entries), stepped at
    the controller's default period with the robot's command held at zero.
    """
    from controller_fmu.core import ControllerParams
    from plant_fmu.core import PlantParams, TableHumanPlant

    plant_values = {"scenario": scenario, "seed": seed, **by_component(params)["plant"]}
    plant = TableHumanPlant(PlantParams.from_mapping(plant_values))
    h = ControllerParams().Ts
    n = n_steps(plant.scenario.duration, h)
    rows = [plant.outputs]
    for k in range(n):
        rows.append(plant.step(k * h, h, 0.0))
    t = [k * h for k in range(n + 1)]
    return leadership(t, [r.x for r in rows], [r.x_des for r in rows], [r.v for r in rows],
                      [r.F_h for r in rows], [r.F_r_act for r in rows])


def verdicts(measures, alone, follow):
    """{"H1": bool, "H2": bool, "H3": bool} of one run (see the module).

    ``measures``: the run's ``leadership`` measures; ``alone``: the human alone's;
    ``follow``: the run's ``follow_lag`` (s, kappa, beta).
    """
    lag, kappa, _ = follow
    return {"H1": measures["W_r_net_max"] <= 0.0, "H2": lag > 0.0 and kappa > 0.0,
            "H3": measures["lead_acc"] <= alone["lead_acc"] + LEAD_TOL}


def run_verdicts(df, alone):
    """``verdicts`` of one run's time-series DataFrame against the human alone's measures."""
    return verdicts(leadership_from_timeseries(df), alone, follow_lag_from_timeseries(df))
