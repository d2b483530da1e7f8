"""Who leads the table, measured: the tables of docs/who-leads.md.

    python -m doctools.who_leads [--seed 0] [--scenario scenario1 ...]
    python -m doctools.who_leads --search 40      # seeded random search, SEARCH_BOX
    python -m doctools.who_leads --claims 2       # the claims at defaults and b0 = -20
    python -m doctools.who_leads --param controller.b0=5 ...  # the verdicts there

Prints, as markdown, (1) each partner's driving and braking work and the table's lead
per phase (``orchestrator.study.leadership``) for every controller at the defaults, (2)
the controlled experiments: one thing switched at a time, and (3) the verdicts of the
definition of "the human leads" (docs/who-leads.md) at the defaults and with a passive
nominal damping. In-process runs (``orchestrator.study.inprocess``); a seed changes only
the sensor noise.
"""

import argparse
import os
import sys
import tempfile

from orchestrator.study.claims import timeseries_metrics
from orchestrator.study.controllers import CONTROLLERS
from orchestrator.study.inprocess import run_in_process
from orchestrator.study.leadership import follow_lag_from_timeseries, leadership_from_timeseries
from orchestrator.study.premise import CONDITIONS, human_alone, verdicts

SCENARIOS = ("scenario1", "scenario2")

# One switch at a time; each entry: (label, what it removes or changes, C.V parameters).
EXPERIMENTS = (
    ("defaults", "", {}),
    ("b0 = 0", "no nominal damping: the robot's b v term only as the intention asks (VIC)",
     {"controller.b0": 0.0}),
    ("Kp = 0", "no predictor term: the robot's force is b v alone", {"controller.Kp": 0.0}),
    ("Kp = 600", "half the predictor's share of the inertia", {"controller.Kp": 600.0}),
    ("no actuator delay", "act_delay = act_tau = 0",
     {"plant.act_delay": 0.0, "plant.act_tau": 0.0}),
    ("no human delay", "human_delay = 0", {"plant.human_delay": 0.0}),
    ("no noise", "v_noise = F_noise = 0", {"plant.v_noise": 0.0, "plant.F_noise": 0.0}),
    ("b0 = 0, no actuator delay", "the remaining driving without the actuator's delay and lag",
     {"controller.b0": 0.0, "plant.act_delay": 0.0, "plant.act_tau": 0.0}),
    ("b0 = 0, no delays", "as above, and human_delay = 0",
     {"controller.b0": 0.0, "plant.act_delay": 0.0, "plant.act_tau": 0.0,
      "plant.human_delay": 0.0}),
    ("b0 = -20", "a passive nominal damping (the robot resists motion by 20 N.s/m)",
     {"controller.b0": -20.0}),
)
PASSIVE = {"controller.b0": -20.0}
# the box of --search: the controller parameters that set who puts energy in
SEARCH_BOX = {"controller.b0": (-40.0, 10.0), "controller.Kp": (0.0, 2400.0),
              "controller.K_RRG_low": (0.5, 10.0), "controller.K_RRG_high": (10.0, 100.0)}


def measure(scenario, controller, seed=0, params=None):
    """(leadership measures, force_lag of the claims, follow_lag) of one in-process run."""
    df = run_in_process(scenario, controller, seed, params)
    return (leadership_from_timeseries(df), timeseries_metrics(df)["force_lag"],
            follow_lag_from_timeseries(df))


def reference_table(scenarios, n=20001):
    """Per scenario: the integrals of a_des^2 and v_des^2 over the reference, their ratio
    (what a damper must outweigh, below) and the jerk cost of docs/claims.md."""
    import numpy as np

    from orchestrator.study.claims import jerk_cost
    from plant_fmu.core.scenario import load_scenario

    lines = [_row(["scenario", "int a_des^2 dt (m2/s3)", "int v_des^2 dt (m2/s)",
                   "ratio (1/s2)", "jerk cost (m2/s5)"]), "|" + " --- |" * 5]
    for s in scenarios:
        sc = load_scenario(str(s))
        t = np.linspace(0.0, sc.duration, n)
        ref = np.array([sc.reference(x) for x in t])
        a2 = float(np.trapezoid(ref[:, 2] ** 2, t))
        v2 = float(np.trapezoid(ref[:, 1] ** 2, t))
        lines.append(_row([str(s), f"{a2:.3f}", f"{v2:.3f}", f"{a2 / v2:.2f}",
                           f"{jerk_cost(s):.3g}"]))
    return "\n".join(lines)


def _row(cells):
    return "| " + " | ".join(cells) + " |"


def work_table(scenarios, seed, params=None):
    head = ["scenario", "controller", "W_h drive", "W_h brake", "W_r drive", "W_r brake",
            "min human net per transport", "max robot net per transport", "lead acc",
            "lead dec", "lead hold", "mean lead acc", "mean lead dec"]
    lines = [_row(head), "|" + " --- |" * len(head)]
    for s in scenarios:
        alone = human_alone(s, seed, params)
        lines.append(_row([s, "human alone", f"{alone['W_h_drive']:.1f}",
                           f"{alone['W_h_brake']:.1f}", "0", "0",
                           f"{alone['W_h_net_min']:+.1f}", "0", f"{alone['lead_acc']:+.3f}",
                           f"{alone['lead_dec']:+.3f}", f"{alone['lead_hold']:+.3f}",
                           f"{alone['lead_acc_mean']:+.3f}", f"{alone['lead_dec_mean']:+.3f}"]))
        for c in CONTROLLERS:
            m, _, _ = measure(s, c, seed, params)
            lines.append(_row([s, c, f"{m['W_h_drive']:.1f}", f"{m['W_h_brake']:.1f}",
                               f"{m['W_r_drive']:.1f}", f"{m['W_r_brake']:.1f}",
                               f"{m['W_h_net_min']:+.1f}", f"{m['W_r_net_max']:+.1f}",
                               f"{m['lead_acc']:+.3f}",
                               f"{m['lead_dec']:+.3f}", f"{m['lead_hold']:+.3f}",
                               f"{m['lead_acc_mean']:+.3f}", f"{m['lead_dec_mean']:+.3f}"]))
    return "\n".join(lines)


def experiment_table(scenarios, seed):
    head = ["experiment", "scenario"] + [
        f"{c}: human drive / brake, robot's max net per transport (J); lead acc (m)"
        for c in CONTROLLERS]
    lines = [_row(head), "|" + " --- |" * len(head)]
    for label, _, params in EXPERIMENTS:
        for s in scenarios:
            cells = []
            for c in CONTROLLERS:
                m, _, _ = measure(s, c, seed, params)
                cells.append(f"{m['W_h_drive']:.1f} / {m['W_h_brake']:.1f}, "
                             f"{m['W_r_net_max']:+.1f}; {m['lead_acc']:+.3f}")
            lines.append(_row([label, s, *cells]))
    return "\n".join(lines)


def verdict_table(scenarios, seed, params=None):
    head = ["scenario", "controller", "H1 (robot's largest net work per transport, J)",
            "H2 (follow lag s; kappa, beta N.s/m)", "H3 (lead acc m, human alone)",
            "cross-correlation lag s"]
    lines = [_row(head), "|" + " --- |" * len(head)]
    held = total = 0
    for s in scenarios:
        alone = human_alone(s, seed, params)
        for c in CONTROLLERS:
            m, lag, follow = measure(s, c, seed, params)
            v = verdicts(m, alone, follow)
            held += sum(v.values())
            total += len(v)

            def word(ok):
                return "holds" if ok else "**fails**"
            lines.append(_row([s, c, f"{word(v['H1'])} ({m['W_r_net_max']:+.1f})",
                               f"{word(v['H2'])} ({follow[0]:+.2f}; {follow[1]:.2f}, "
                               f"{follow[2]:+.0f})",
                               f"{word(v['H3'])} ({m['lead_acc']:+.3f}, "
                               f"{alone['lead_acc']:+.3f})", f"{lag:+.2f}"]))
    lines.append("")
    lines.append(f"{held} of {total} conditions hold.")
    return "\n".join(lines)


def count_held(scenarios, seed, params=None):
    """(conditions held, of how many, the failing (scenario, controller, condition))."""
    held, failing = 0, []
    for s in scenarios:
        alone = human_alone(s, seed, params)
        for c in CONTROLLERS:
            m, _, follow = measure(s, c, seed, params)
            for name, ok in verdicts(m, alone, follow).items():
                held += ok
                if not ok:
                    failing.append((s, c, name))
    return held, len(CONDITIONS) * len(scenarios) * len(CONTROLLERS), failing


def search_points(trials, rng_seed=0):
    """(k, params) of the seeded random search of SEARCH_BOX, one decimal per value."""
    import random

    rng = random.Random(rng_seed)
    for k in range(trials):
        yield k, {name: round(rng.uniform(lo, hi), 1) for name, (lo, hi) in SEARCH_BOX.items()}


def search(scenarios, trials, seed=0, rng_seed=0):
    """A seeded random search of SEARCH_BOX for a point where the human leads everywhere."""
    lines = ["| trial | " + " | ".join(SEARCH_BOX) + " | held | failing |",
             "|" + " --- |" * (len(SEARCH_BOX) + 3)]
    best = None
    for k, params in search_points(trials, rng_seed):
        held, total, failing = count_held(scenarios, seed, params)
        kinds = sorted({f for _, _, f in failing})
        lines.append(f"| {k} | " + " | ".join(f"{v:g}" for v in params.values())
                     + f" | {held}/{total} | {', '.join(kinds) or '-'} |")
        if best is None or held > best[0]:
            best = (held, total, params)
    lines += ["", f"Best: {best[0]} of {best[1]} conditions, at {best[2]}."]
    return "\n".join(lines)


def search_claims(scenarios, trials, seeds=3, rng_seed=0):
    """The same seeded search, scoring the claim catalogue where the human leads everywhere.

    For each point of ``search_points``: the conditions held and, where all hold, the
    (claim, scenario) verdicts that hold on the mean over ``seeds``.
    """
    from orchestrator.study import claims
    from orchestrator.study.tune import run_and_check

    lines = ["| trial | " + " | ".join(SEARCH_BOX) + " | held | claims on the mean |",
             "|" + " --- |" * (len(SEARCH_BOX) + 3)]
    best = None
    for k, params in search_points(trials, rng_seed):
        held, total, _ = count_held(scenarios, 0, params)
        score = "-"
        if held == total:
            with tempfile.TemporaryDirectory() as tmp:
                results, _ = run_and_check(os.path.join(tmp, "batch"), list(scenarios), seeds,
                                           params, workers=1)
            _, on_mean, n = claims.summary_counts(results)
            score = f"{on_mean}/{n}"
            if best is None or on_mean > best[0]:
                best = (on_mean, n, params)
        lines.append(f"| {k} | " + " | ".join(f"{v:g}" for v in params.values())
                     + f" | {held}/{total} | {score} |")
    lines.append("")
    lines.append("No point where the human leads everywhere." if best is None else
                 f"Best where the human leads everywhere: {best[0]} of {best[1]} on the mean, "
                 f"at {best[2]}.")
    return "\n".join(lines)


def claims_counts(seeds, params_sets, scenarios=SCENARIOS):
    """The claim catalogue's (every seed, mean, total) at each parameter set."""
    from orchestrator.study import claims
    from orchestrator.study.tune import run_and_check

    lines = ["| parameters | held on the mean and every seed | held on the mean | of |",
             "| --- | --- | --- | --- |"]
    failing = []
    for label, params in params_sets:
        with tempfile.TemporaryDirectory() as tmp:
            results, _ = run_and_check(os.path.join(tmp, "batch"), list(scenarios), seeds,
                                       params, workers=1)
        everywhere, on_mean, total = claims.summary_counts(results)
        lines.append(f"| {label} | {everywhere} | {on_mean} | {total} |")
        bad = [f"{r['id']} ({r['scenario']})" for r in results if r["mean"] is False]
        failing.append(f"- {label}, failing on the mean: {', '.join(bad) or 'none'}")
    return "\n".join(lines + [""] + failing)


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m doctools.who_leads")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--scenario", action="append", default=None,
                        help="a scenario name or file (repeatable; default: the shipped two)")
    parser.add_argument("--search", type=int, default=0, metavar="TRIALS",
                        help="random search of SEARCH_BOX instead of the tables")
    parser.add_argument("--search-claims", type=int, default=0, metavar="TRIALS",
                        help="the same search, with the claims (3 seeds) where the human leads")
    parser.add_argument("--claims", type=int, default=0, metavar="SEEDS",
                        help="the claim counts at the defaults and b0 = -20 instead of the tables")
    parser.add_argument("--param", action="append", default=[], metavar="C.V=VALUE",
                        help="the verdicts and the work table at these parameters only")
    args = parser.parse_args(argv)
    scenarios = tuple(args.scenario) if args.scenario else SCENARIOS
    if args.param:
        from orchestrator.study.parameters import parse_value

        params = {}
        for item in args.param:
            address, sep, value = item.partition("=")
            if not sep:
                parser.error(f"--param {item!r}: expected COMPONENT.VARIABLE=VALUE")
            params[address.strip()] = parse_value(value.strip())
        print(f"## Does the human lead? At {params} (seed {args.seed})\n")
        print(verdict_table(scenarios, args.seed, params))
        print(f"\n## Work and lead there (seed {args.seed})\n")
        print(work_table(scenarios, args.seed, params))
        print("\n## The references\n")
        print(reference_table(scenarios))
        return 0
    if args.search:
        print(search(scenarios, args.search, args.seed))
        return 0
    if args.search_claims:
        print(search_claims(scenarios, args.search_claims))
        return 0
    if args.claims:
        print(claims_counts(args.claims, [("defaults", {}), ("b0 = 0", {"controller.b0": 0.0}),
                                          ("b0 = -20", PASSIVE)], scenarios))
        return 0
    print(f"## Work and lead at the defaults (seed {args.seed})\n")
    print(work_table(scenarios, args.seed))
    print(f"\n## One switch at a time (seed {args.seed})\n")
    for label, what, _ in EXPERIMENTS:
        if what:
            print(f"- {label}: {what}")
    print()
    print(experiment_table(scenarios, args.seed))
    print(f"\n## Does the human lead? Defaults (seed {args.seed})\n")
    print(verdict_table(scenarios, args.seed))
    print(f"\n## Does the human lead? No nominal damping, b0 = 0 (seed {args.seed})\n")
    print(verdict_table(scenarios, args.seed, {"controller.b0": 0.0}))
    print(f"\n## Does the human lead? Passive nominal damping, b0 = -20 N.s/m (seed {args.seed})"
          "\n")
    print(verdict_table(scenarios, args.seed, PASSIVE))
    print(f"\n## Work and lead with b0 = -20 N.s/m (seed {args.seed})\n")
    print(work_table(scenarios, args.seed, PASSIVE))
    print("\n## The references\n")
    print(reference_table(scenarios))
    return 0


if __name__ == "__main__":
    sys.exit(main())
