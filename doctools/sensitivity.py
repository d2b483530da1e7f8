"""How robust the Chapter 4 orderings are: ``python -m doctools.sensitivity``.

The defaults were chosen with a seeded (1 + 1) evolution strategy that maximised
the smallest relative margin of the Chapter 4 orderings the defaults must
reproduce (``docs/claims.md``) but one
(``NOT_SEARCHED``; means over 8 seeds, parameters rounded to two significant
digits at every step, damping bounds at +-80 N.s/m); ``--search N``
reruns it from the starting point below. Without ``--search`` the module prints the
margins at the point the search chose, on two disjoint seed sets, then the smallest
margins when each parameter in turn is scaled by 0.8 and 1.25 (6 seeds). That point is
the defaults with the nominal damping the search ended on, b0 = +20 N.s/m: the shipped
``robot_drives`` profile (the defaults now have a passive b0 = -20 N.s/m, at which the
human leads and most of these orderings fail; docs/who-leads.md). A margin is the
relative amount by which an ordering holds: negative means it fails.
docs/parameters.md quotes this output.
"""

import argparse
import math
import random
import sys

import pandas as pd

from orchestrator.study.controllers import CONTROLLERS
from orchestrator.study.inprocess import run_in_process
from orchestrator.study.metrics import metrics_from_timeseries

# the hand-chosen first guess the search started from
START = {"controller.Kp": 1000.0, "controller.b0": 20.0, "controller.K_RRG_low": 10.0,
         "controller.K_RRG_high": 40.0, "controller.v_scale": 0.2, "controller.dF_scale": 100.0,
         "controller.tau_dF": 0.05, "controller.kp_ifc": 0.5, "controller.ki_ifc": 2.0,
         "controller.R_w": 1.0, "plant.Kp_h": 300.0, "plant.Kd_h": 120.0,
         "plant.human_delay": 0.05, "plant.act_delay": 0.02, "plant.act_tau": 0.03}
# (low, high): the physically plausible box the search stayed in
BOUNDS = {"controller.Kp": (100, 3000), "controller.b0": (2, 40), "controller.K_RRG_low": (0.5, 30),
          "controller.K_RRG_high": (10, 100), "controller.v_scale": (0.03, 0.5),
          "controller.dF_scale": (20, 400), "controller.tau_dF": (0.01, 0.2),
          "controller.kp_ifc": (0.1, 3), "controller.ki_ifc": (0.5, 20),
          "controller.R_w": (1, 300), "plant.Kp_h": (200, 800), "plant.Kd_h": (50, 200),
          "plant.human_delay": (0.05, 0.2), "plant.act_delay": (0.01, 0.05),
          "plant.act_tau": (0.01, 0.08)}
SCENARIOS = ("scenario1", "scenario2")

# Left out of the search's objective and checked afterwards: a first search over all
# orderings ended on a point where this one held by chance and flipped when the
# parameters were rounded; it moves by several percent for 20 % parameter changes.
NOT_SEARCHED = ("IFC's relative reduction of VIC's F_int larger in scenario2",)


def metric_means(params, seeds):
    rows = []
    for scenario in SCENARIOS:
        for controller in CONTROLLERS:
            for seed in seeds:
                m = metrics_from_timeseries(run_in_process(scenario, controller, seed, params))
                rows.append({"scenario": scenario, "controller": controller, **m})
    return pd.DataFrame(rows).groupby(["scenario", "controller"]).mean()


def _below(a, b):
    """Relative margin of a < b."""
    return (b - a) / max(abs(a), abs(b), 1e-12)


def margins(means):
    """{ordering: relative margin} for every ordering the defaults must reproduce."""
    out = {}
    names = list(CONTROLLERS)
    for sc in SCENARIOS:
        m = means.loc[sc]
        for k in ("ISE", "ITSE"):
            out[f"{sc}: {k} VIC < SIC"] = _below(m[k]["VIC"], m[k]["SIC"])
        for k in ("F_h_avg", "F_r_avg", "F_int_avg"):
            out[f"{sc}: {k} SIC+IFC < SIC"] = _below(m[k]["SIC+IFC"], m[k]["SIC"])
        for k in ("F_h_avg", "F_r_avg"):
            out[f"{sc}: {k} VIC < SIC"] = _below(m[k]["VIC"], m[k]["SIC"])
        for k in ("F_int_avg", "E_r", "E_h"):
            out[f"{sc}: {k} highest under SIC"] = min(_below(m[k][c], m[k]["SIC"])
                                                      for c in names if c != "SIC")
        for k in ("E_r", "E_h"):
            out[f"{sc}: {k} VIC < SIC+IFC"] = _below(m[k]["VIC"], m[k]["SIC+IFC"])
        out[f"{sc}: F_int_avg lowest under VIC+IFC"] = min(
            _below(m["F_int_avg"]["VIC+IFC"], m["F_int_avg"][c]) for c in names if c != "VIC+IFC")
        out[f"{sc}: efficiency highest under VIC+IFC"] = min(
            _below(m["efficiency"][c], m["efficiency"]["VIC+IFC"])
            for c in names if c != "VIC+IFC")
    f1, f2 = means.loc["scenario1"]["F_int_avg"], means.loc["scenario2"]["F_int_avg"]
    for c in names:
        out[f"F_int_avg higher in scenario2 under {c}"] = _below(f1[c], f2[c])
    for base in ("SIC", "VIC"):
        r1 = 1.0 - f1[base + "+IFC"] / f1[base]
        r2 = 1.0 - f2[base + "+IFC"] / f2[base]
        out[f"IFC's relative reduction of {base}'s F_int larger in scenario2"] = r2 - r1
    return out


def _worst(params, seeds, n=3):
    return sorted(margins(metric_means(params, seeds)).items(), key=lambda kv: kv[1])[:n]


def search(iterations, seed=7, seeds=range(8)):
    """(1 + 1) evolution strategy on the smallest margin; returns (params, score)."""
    rng = random.Random(seed)

    def clip(p):
        return {k: float(f"{min(max(v, BOUNDS[k][0]), BOUNDS[k][1]):.2g}") for k, v in p.items()}

    def score(p):
        values = sorted(v for k, v in margins(metric_means(p, seeds)).items()
                        if k not in NOT_SEARCHED)
        return values[0] + 0.1 * sum(values[:5]) / 5

    best = clip(START)
    best_score = score(best)
    for i in range(iterations):
        cand = dict(best)
        for k in rng.sample(sorted(BOUNDS), k=rng.randint(1, 4)):
            cand[k] = best[k] * math.exp(rng.gauss(0.0, 0.25))
        cand = clip(cand)
        s = score(cand)
        if s > best_score:
            best, best_score = cand, s
            print(f"iteration {i + 1}: score {s:.4f} {best}", flush=True)
    return best, best_score


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m doctools.sensitivity")
    parser.add_argument("--search", type=int, default=0, metavar="N",
                        help="run the parameter search for N iterations instead")
    args = parser.parse_args(argv)
    if args.search:
        search(args.search)
        return 0
    from orchestrator.study.batch.spec import shipped_fixed

    base = shipped_fixed("robot_drives")
    for label, seeds in (("seeds 0-9", range(10)), ("seeds 10-19", range(10, 20))):
        print(f"robot_drives, {label}: smallest margins")
        for name, value in _worst(base, seeds, n=4):
            print(f"  {value:+.3f}  {name}")
    print("one parameter scaled (seeds 0-5): the two smallest margins")
    from controller_fmu.core import ControllerParams
    from plant_fmu.core import PlantParams
    defaults = {"controller": ControllerParams(), "plant": PlantParams()}
    for address in BOUNDS:
        component, name = address.split(".")
        for factor in (0.8, 1.25):
            value = base.get(address, getattr(defaults[component], name)) * factor
            worst = _worst({**base, address: value}, range(6), n=2)
            cells = "; ".join(f"{v:+.3f} {n}" for n, v in worst)
            print(f"  {address} x{factor}: {cells}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
