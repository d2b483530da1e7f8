"""Who leads the table, measured: the tables of docs/who-leads.md.

    python -m doctools.who_leads [--seed 0] [--scenario scenario1 ...]
    python -m doctools.who_leads --search 40      # seeded random search, SEARCH_BOX
    python -m doctools.who_leads --claims 2       # the claims at the defaults, b0 = 0, +20
    python -m doctools.who_leads --param controller.b0=5 ...  # the verdicts there
    python -m doctools.who_leads --trials TUNE_DIR  # per claim, the tune's trials it held in
    python -m doctools.who_leads --conflicts      # ISE, internal force by phase, energies
    python -m doctools.who_leads --count 10 [--population]  # the premise over seeds

Prints, as markdown, (1) each partner's driving and braking work and the table's lead
per phase (``orchestrator.study.leadership``) for every controller with the active damping
of the robot_drives profile, (2) the controlled experiments: one thing switched at a time,
and (3) the verdicts of the definition of "the human leads" (docs/who-leads.md) there,
with no nominal damping, and at the defaults (a passive nominal damping). In-process
runs (``orchestrator.study.inprocess``); a seed changes only the sensor noise.
"""

import argparse
import os
import sys
import tempfile

from orchestrator.study.batch.spec import shipped_fixed
from orchestrator.study.claims import timeseries_metrics
from orchestrator.study.controllers import CONTROLLERS
from orchestrator.study.inprocess import run_in_process
from orchestrator.study.leadership import follow_lag_from_timeseries, leadership_from_timeseries
from orchestrator.study.premise import CONDITIONS, human_alone, verdicts

SCENARIOS = ("scenario1", "scenario2")

# The active nominal damping of the shipped robot_drives profile (b0 = +20 N.s/m, the
# default before the premise was measured): where the robot leads, and what is switched.
ROBOT_DRIVES = shipped_fixed("robot_drives")

# One switch at a time on top of ROBOT_DRIVES; each entry: (label, what it removes or
# changes, C.V parameters). The last row is the defaults.
EXPERIMENTS = tuple((label, what, {**ROBOT_DRIVES, **params}) for label, what, params in (
    ("b0 = +20", "", {}),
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
)) + (("defaults", "b0 = -20 N.s/m, a passive nominal damping (the robot resists motion by "
       "20 N.s/m)", {}),)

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


def conflict_table(scenarios, seed, params=None):
    """Per controller: ISE, the average internal force (2.41) split by the phase of the
    reference in which it arises (accelerate, decelerate, hold; each the share of (3.5)'s
    held sum over that phase's steps, divided by the whole duration, so the phases and the
    time before the first move add up to F_int_avg_241), the energies and the efficiency;
    the human alone (the robot's force held at 0) for comparison."""
    import numpy as np

    from orchestrator.study.leadership import phase_points
    from orchestrator.study.metrics import internal_force_241, metrics_from_timeseries

    head = ["scenario", "controller", "ISE", "F_int_avg_241", "of it: acc", "dec", "hold",
            "E_h", "E_r", "efficiency"]
    lines = [_row(head), "|" + " --- |" * len(head)]
    idle = {**(params or {}), "controller.Kp": 0.0, "controller.b0": 0.0}
    for s in scenarios:
        alone = metrics_from_timeseries(run_in_process(s, "SIC", seed, idle))
        lines.append(_row([s, "human alone", f"{alone['ISE']:.4g}", "0", "", "", "",
                           f"{alone['E_h']:.1f}", "0", ""]))
        for c in CONTROLLERS:
            df = run_in_process(s, c, seed, params)
            m = metrics_from_timeseries(df)
            t = df["time"].to_numpy()
            held = np.abs(internal_force_241(df["plant.F_h"], df["plant.F_r_act"]))[1:] \
                * np.diff(t)  # step k-1 -> k carries the value at t_k, as (3.5)
            share = {}
            for phase, parts in phase_points(df["plant.x_des"].to_numpy()).items():
                steps = [k - 1 for idx, _ in parts for k in idx if k > 0]
                share[phase] = float(np.sum(held[steps])) / float(t[-1] - t[0])
            lines.append(_row([s, c, f"{m['ISE']:.4g}", f"{m['F_int_avg_241']:.3f}",
                               f"{share['acc']:.3f}", f"{share['dec']:.3f}",
                               f"{share['hold']:.3f}", f"{m['E_h']:.1f}", f"{m['E_r']:.1f}",
                               f"{m['efficiency']:.3f}"]))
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


def premise_counts(scenarios, seeds, params=None, population=False):
    """Per seed: the conditions of the premise that fail (of how many), at ``params``; with
    ``population`` each seed's virtual human is drawn (``orchestrator.study.population``)."""
    from orchestrator.study.population import draw_human

    lines = ["| seed | conditions failing | of |", "| --- | --- | --- |"]
    failed = total = 0
    for seed in range(seeds):
        p = {**(params or {}), **(draw_human(seed) if population else {})}
        held, n, failing = count_held(scenarios, seed, p)
        lines.append(f"| {seed} | {len(failing)} | {n} |")
        failed, total = failed + len(failing), total + n
    return "\n".join(lines + ["", f"{total - failed} of {total} conditions hold."])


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


def trial_claims(tune_dir):
    """Per (claim, scenario) of a tune with ``human_leads = true``: in how many trials where
    the human leads everywhere, and in how many of all trials, it held on every seed.

    Read from the tune's ``trials.csv`` (``failing``: the results not held on every seed of
    a trial; ``premise_failures``: the premise's conditions that fail), with the catalogue's
    (claim, scenario) pairs from the first trial's batch directory (its runs are done, so
    ``run_and_check`` only reads them)."""
    import json

    import pandas as pd

    from orchestrator.study.batch.spec import load_spec
    from orchestrator.study.tune import run_and_check

    trials = pd.read_csv(os.path.join(tune_dir, "trials.csv"))
    trials = trials[trials["state"] == "COMPLETE"]
    if "premise_failures" not in trials:
        raise SystemExit(f"{tune_dir}: trials.csv has no premise_failures (not a tune with "
                         "human_leads = true)")
    first = trials.iloc[0]
    spec = load_spec(os.path.join(tune_dir, first["dir"], "spec.toml"))
    results, _ = run_and_check(os.path.join(tune_dir, first["dir"]), list(spec.scenarios),
                               len(spec.seeds), dict(spec.fixed), workers=1)
    failing = [set(json.loads(f)) for f in trials["failing"]]
    feasible = (trials["premise_failures"] == 0).to_numpy()
    n_feasible = int(feasible.sum())
    lines = [f"{len(trials)} trials, {n_feasible} with the human leading everywhere.", "",
             "| claim | scenario | held where the human leads (of "
             f"{n_feasible}) | held in all trials (of {len(trials)}) |",
             "| --- | --- | --- | --- |"]
    for r in results:
        key = f"{r['id']}@{r['scenario']}"
        held = [key not in f for f in failing]
        lines.append(f"| `{r['id']}` | {r['scenario']} | "
                     f"{sum(h for h, ok in zip(held, feasible, strict=True) if ok)} | "
                     f"{sum(held)} |")
    return "\n".join(lines)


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
                        help="the claim counts at the defaults, b0 = 0 and b0 = +20 instead of the "
                        "tables")
    parser.add_argument("--count", type=int, default=0, metavar="SEEDS",
                        help="the premise's failing conditions per seed (with --param)")
    parser.add_argument("--population", action="store_true",
                        help="with --count: draw each seed's virtual human")
    parser.add_argument("--conflicts", action="store_true",
                        help="ISE, internal force by phase, energies: defaults and b0 = +20")
    parser.add_argument("--trials", metavar="TUNE_DIR",
                        help="per claim: the trials of a human_leads tune where it held")
    parser.add_argument("--param", action="append", default=[], metavar="C.V=VALUE",
                        help="the verdicts and the work table at these parameters only")
    args = parser.parse_args(argv)
    scenarios = tuple(args.scenario) if args.scenario else SCENARIOS
    params = {}
    if args.param:
        from orchestrator.study.parameters import parse_value

        for item in args.param:
            address, sep, value = item.partition("=")
            if not sep:
                parser.error(f"--param {item!r}: expected COMPONENT.VARIABLE=VALUE")
            params[address.strip()] = parse_value(value.strip())
    if args.count:
        print(premise_counts(scenarios, args.count, params, args.population))
        return 0
    if args.param:
        print(f"## Does the human lead? At {params} (seed {args.seed})\n")
        print(verdict_table(scenarios, args.seed, params))
        print(f"\n## Work and lead there (seed {args.seed})\n")
        print(work_table(scenarios, args.seed, params))
        print("\n## The references\n")
        print(reference_table(scenarios))
        return 0
    if args.trials:
        print(trial_claims(args.trials))
        return 0
    if args.conflicts:
        print(f"## Where the conflicts arise: the defaults (seed {args.seed})\n")
        print(conflict_table(scenarios, args.seed))
        print(f"\n## The same with b0 = +20 N.s/m, the robot_drives profile (seed {args.seed})\n")
        print(conflict_table(scenarios, args.seed, ROBOT_DRIVES))
        return 0
    if args.search:
        print(search(scenarios, args.search, args.seed))
        return 0
    if args.search_claims:
        print(search_claims(scenarios, args.search_claims))
        return 0
    if args.claims:
        print(claims_counts(args.claims, [("defaults", {}), ("b0 = 0", {"controller.b0": 0.0}),
                                          ("b0 = +20", ROBOT_DRIVES)], scenarios))
        return 0
    print(f"## Work and lead with b0 = +20 N.s/m, the robot_drives profile (seed {args.seed})\n")
    print(work_table(scenarios, args.seed, ROBOT_DRIVES))
    print(f"\n## One switch at a time (seed {args.seed})\n")
    for label, what, _ in EXPERIMENTS:
        if what:
            print(f"- {label}: {what}")
    print()
    print(experiment_table(scenarios, args.seed))
    print(f"\n## Does the human lead? b0 = +20 N.s/m (seed {args.seed})\n")
    print(verdict_table(scenarios, args.seed, ROBOT_DRIVES))
    print(f"\n## Does the human lead? No nominal damping, b0 = 0 (seed {args.seed})\n")
    print(verdict_table(scenarios, args.seed, {"controller.b0": 0.0}))
    print(f"\n## Does the human lead? The defaults, b0 = -20 N.s/m (seed {args.seed})\n")
    print(verdict_table(scenarios, args.seed))
    print(f"\n## Work and lead at the defaults (seed {args.seed})\n")
    print(work_table(scenarios, args.seed))
    print("\n## The references\n")
    print(reference_table(scenarios))
    return 0


if __name__ == "__main__":
    sys.exit(main())
