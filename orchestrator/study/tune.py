"""``phri-cosim tune SPEC.toml --out DIR``: search the controller's free parameters for the claims.

A study is a TOML file::

    trials = 40                          # total trials (a rerun continues to this many)
    seeds = 3                            # seeds per trial, on every tuning scenario
    scenarios = ["scenario1", "scenario2"]
    heldout = ["data/heldout/short_quick.toml", ...]   # never seen by the search
    heldout_seeds = 10
    sampler = "nsga2"                    # Optuna's NSGA-II, or "tpe"
    seed = 0                             # the sampler's seed
    runner = "in-process"                # or "fmu"
    human_leads = false                  # true: only trials where the human leads count
    [space]                              # "C.V" = [low, high] (floats), [true, false] (choice)
    "controller.v_scale" = [0.05, 0.5]
    [fixed]                              # "C.V" = value, for every run

Each trial is one batch (``orchestrator.study.batch.run_batch``: the four
controllers x the tuning scenarios x ``seeds``) in ``DIR/trials/<hash of its
parameters>/``, run by local processes or Dask (``--dask-local``). Two objectives,
through Optuna's multi-objective sampler: the number of (claim, scenario) results
that hold on the mean and on every seed (maximised), and the mean ISE of VIC+IFC
over the tuning scenarios (minimised). Every trial is recorded in ``DIR/study.db``
(Optuna's SQLite storage) and ``DIR/trials.csv``; a rerun after a kill, Ctrl-C or
SIGTERM resumes (a trial cut off or interrupted mid-way is run again with the same
parameters, its batch resuming where it stopped, and the sampler's sequence goes on
where it was: :func:`_sampler`). Then the held-out check: the chosen trial (most claims
held, then lowest ISE) and the defaults, on the held-out scenarios with
``heldout_seeds`` seeds, written to ``DIR/heldout.md``; figures in ``DIR``:
``tradeoff.png`` (claims held vs ISE; E_h/E_r vs efficiency of VIC+IFC) and
``importances.png`` (PED-ANOVA importances of each parameter for the claims held).

With ``human_leads = true`` the thesis's premise is a constraint: each trial also counts
the conditions of ``orchestrator.study.premise`` that fail over its runs (``premise_failures``
in ``trials.csv``), the sampler treats a trial with failures as infeasible (Optuna's
``Trial.set_constraint``), the chosen trial is the best feasible one, and the held-out check
counts the failures of the chosen trial and of the defaults on every scenario.
"""

import hashlib
import json
import math
import os

import numpy as np
import pandas as pd

from ..engine import outdir
from ..engine.errors import ConfigError
from . import claims as claims_mod
from .controllers import CONTROLLERS
from .premise import CONDITIONS

RUNNERS = ("in-process", "fmu")
STUDY_KEYS = ("trials", "seeds", "scenarios", "heldout", "heldout_seeds", "sampler", "seed",
              "runner", "space", "fixed", "human_leads")


class TuneSpecError(ConfigError):
    """A tuning study spec that cannot be used."""


def load_study_spec(path):
    """The validated study spec as a dict, paths resolved against the spec's folder."""
    from .batch.spec import read_toml_file

    data = read_toml_file(path, "tuning spec", TuneSpecError)
    base = os.path.dirname(os.path.abspath(path))
    unknown = sorted(set(data) - set(STUDY_KEYS))
    if unknown:
        raise TuneSpecError(f"{path}: unknown key(s) {', '.join(unknown)}; allowed: "
                            f"{', '.join(STUDY_KEYS)}")
    spec = {"trials": 20, "seeds": 3, "scenarios": ["scenario1", "scenario2"], "heldout": [],
            "heldout_seeds": 10, "sampler": "nsga2", "seed": 0, "runner": "in-process",
            "space": {}, "fixed": {}, "human_leads": False, **data}
    if not isinstance(spec["human_leads"], bool):
        raise TuneSpecError(f"{path}: 'human_leads' must be true or false, got "
                            f"{spec['human_leads']!r}")
    for key in ("trials", "seeds", "heldout_seeds", "seed"):
        if not isinstance(spec[key], int) or isinstance(spec[key], bool) or spec[key] < 0:
            raise TuneSpecError(f"{path}: {key!r} must be a whole number >= 0, got "
                                f"{spec[key]!r}")
    if spec["seeds"] < 1:
        raise TuneSpecError(f"{path}: 'seeds' must be at least 1")
    if spec["sampler"] not in ("nsga2", "tpe"):
        raise TuneSpecError(f"{path}: 'sampler' must be \"nsga2\" or \"tpe\", got "
                            f"{spec['sampler']!r}")
    if not spec["space"]:
        raise TuneSpecError(f"{path}: [space] is empty; give \"C.V\" = [low, high] ranges")
    for address, rng in spec["space"].items():
        ok = isinstance(rng, list) and len(rng) >= 2 and (
            all(isinstance(v, bool) for v in rng) or (
                len(rng) == 2 and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                      for v in rng) and rng[0] < rng[1]))
        if not ok or "." not in address:
            raise TuneSpecError(f"{path}: [space] {address!r} must be \"COMPONENT.VARIABLE\" = "
                                f"[low, high] with low < high, or a list of true/false; got "
                                f"{rng!r}")

    def resolve(s):
        candidate = os.path.join(base, s)
        return os.path.abspath(candidate) if s.endswith(".toml") else s
    spec["scenarios"] = [resolve(s) for s in spec["scenarios"]]
    spec["heldout"] = [resolve(s) for s in spec["heldout"]]
    return spec


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    return repr(float(v)) if isinstance(v, float) else repr(v)


def write_batch_spec(path, scenarios, seeds, params, population=False):
    lines = [f"scenarios = {json.dumps(list(scenarios))}",
             f"controllers = {json.dumps(list(CONTROLLERS))}", f"seeds = {int(seeds)}"]
    if population:
        lines.append("human_population = true")
    lines += ["", "[fixed]"]
    lines += [f"{json.dumps(k)} = {_toml_value(v)}" for k, v in sorted(params.items())]
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("\n".join(lines) + "\n")


def params_key(params):
    text = json.dumps({k: params[k] for k in sorted(params)}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def run_and_check(out_dir, scenarios, seeds, params, runner="in-process", workers=None,
                  dask_local=False, population=False):
    """Run one batch (resumable) and check the catalogue; returns (results, metrics rows).

    ``population``: draw a virtual human per seed (``human_population``)."""
    from .batch import load_metrics, run_batch
    from .report import read_timeseries

    os.makedirs(out_dir, exist_ok=True)
    spec_path = os.path.join(out_dir, "spec.toml")
    write_batch_spec(spec_path, scenarios, seeds, params, population)
    outcome = run_batch(spec_path, out_dir, runner=runner, workers=workers,
                        dask_local=dask_local, save_timeseries=True, progress=False)
    if outcome.interrupted:  # Ctrl-C or SIGTERM: the finished runs are kept, nothing scored
        raise outcome.interrupt
    metrics = load_metrics(out_dir)
    ok = metrics[metrics["status"] == "ok"]
    if len(ok) < len(metrics):
        raise ConfigError(f"{out_dir}: {len(metrics) - len(ok)} run(s) failed; see metrics.csv")
    series = {}
    for run_id in ok["run_id"]:
        df = read_timeseries(out_dir, run_id)
        if df is not None:
            series[run_id] = df
    runs = claims_mod.add_timeseries_metrics(ok, series)
    speeds = {}
    for label, source in _labels(scenarios).items():
        speeds[label] = claims_mod.jerk_cost(source)
    return claims_mod.evaluate(runs, speeds), runs


def premise_failures(out_dir, runs, scenarios, params):
    """The (run_id, condition) pairs of ``orchestrator.study.premise`` that fail over the
    batch's runs (their saved time series), each against the human alone of its scenario."""
    from . import premise
    from .report import read_timeseries

    sources = _labels(scenarios)
    alone, failing = {}, []
    for run in runs.itertuples(index=False):
        df = read_timeseries(out_dir, run.run_id)
        if df is None:
            raise ConfigError(f"{out_dir}: run {run.run_id} kept no time series; the premise "
                              "is read from it")
        key = (sources[run.scenario], int(run.seed))
        if key not in alone:
            alone[key] = premise.human_alone(key[0], key[1], params)
        for name, ok in premise.run_verdicts(df, alone[key]).items():
            if not ok:
                failing.append((run.run_id, name))
    return failing


def _labels(scenarios):
    from plant_fmu.core.scenario import load_scenario

    return {load_scenario(s).name: s for s in scenarios}


def objectives(results, runs):
    held, _, total = claims_mod.summary_counts(results)
    vi = runs[runs["controller"] == "VIC+IFC"]
    return held, float(vi["ISE"].mean()), total


def _suggest(trial, space):
    params = {}
    for address, rng in space.items():
        if all(isinstance(v, bool) for v in rng):
            params[address] = trial.suggest_categorical(address, list(rng))
        else:
            lo, hi = float(rng[0]), float(rng[1])
            log = lo > 0 and hi / lo >= 10
            params[address] = float(f"{trial.suggest_float(address, lo, hi, log=log):.3g}")
    return params


def check_options(spec, workers=None, dask_local=False):
    """The options and the spec's runs, checked before any trial runs (a ConfigError
    names the bad one): the options as a batch takes them, the runner, the scenarios."""
    from plant_fmu.core.scenario import load_scenario

    from .batch.run import BatchOptions
    from .errors import translate_core_errors

    BatchOptions(workers=workers, dask_local=dask_local).check()
    if spec["runner"] not in RUNNERS:
        raise TuneSpecError(f"'runner' must be one of {', '.join(map(repr, RUNNERS))}, got "
                            f"{spec['runner']!r}")
    for name in (*spec["scenarios"], *spec["heldout"]):
        translate_core_errors(load_scenario)(name)
    if not spec["scenarios"]:
        raise TuneSpecError("'scenarios' is empty; give the tuning scenarios")


def _drawn(study):
    """The trials that count in the sampler's sequence: finished and not interrupted
    (an interrupted trial is run again, and that rerun counts)."""
    from optuna.trial import TrialState

    return sum(1 for t in study.get_trials(deepcopy=False)
               if t.state in (TrialState.COMPLETE, TrialState.FAIL, TrialState.PRUNED)
               and not t.user_attrs.get("interrupted"))


def _sampler(spec, index):
    """The sampler of trial ``index`` of the sequence, seeded by the study's seed and
    ``index``: a resumed study draws what an uninterrupted one would have drawn next,
    instead of restarting the sequence (the history it learns from is in the storage)."""
    import optuna

    seed = int.from_bytes(hashlib.sha256(f"{spec['seed']}/{index}".encode()).digest()[:4],
                          "little")
    if spec["sampler"] == "nsga2":
        return optuna.samplers.NSGAIISampler(seed=seed, population_size=10)
    return optuna.samplers.TPESampler(seed=seed, multivariate=True)


def _requeue_cut_off(study, echo):
    """Trials cut off by a kill (left RUNNING) are failed; those and the trials stopped by
    Ctrl-C or SIGTERM (failed, ``interrupted``) run again with the same parameters, once."""
    from optuna.trial import TrialState

    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        study._storage.set_trial_user_attr(t._trial_id, "interrupted", "cut off")
        study._storage.set_trial_state_values(t._trial_id, TrialState.FAIL)
        study.enqueue_trial(t.params)
        echo(f"tune: trial {t.number} was cut off; its parameters run again")
    trials = study.get_trials(deepcopy=False)
    for t in trials:
        if t.state != TrialState.FAIL or not t.user_attrs.get("interrupted"):
            continue
        later = [u.system_attrs.get("fixed_params") if u.state == TrialState.WAITING
                 else u.params for u in trials if u.number > t.number]
        if t.params in later:
            continue  # queued already, or run again
        study.enqueue_trial(t.params)
        echo(f"tune: trial {t.number} was interrupted; its parameters run again")


def tune(spec_path, out_dir, workers=None, dask_local=False, echo=print, force=False):
    """Run (or resume) a study; returns the path of ``heldout.md``.

    ``DIR`` is claimed as ``orchestrator.engine.outdir`` says (a second tune on it is
    refused). Ctrl-C or SIGTERM stops the running trial's batch (its finished runs are
    kept), records the trial as failed with ``interrupted`` (not scored) and raises
    the interrupt; a rerun runs that trial's parameters again, then continues."""
    spec = load_study_spec(spec_path)
    check_options(spec, workers, dask_local)
    with outdir.claim(out_dir, "tune", force=force):
        return _tune(spec, out_dir, workers, dask_local, echo)


def _tune(spec, out_dir, workers, dask_local, echo):
    import optuna
    from optuna.trial import TrialState

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = f"sqlite:///{os.path.abspath(os.path.join(out_dir, 'study.db'))}"
    study = optuna.create_study(study_name="claims", storage=storage,
                                sampler=_sampler(spec, 0),
                                directions=["maximize", "minimize"], load_if_exists=True)
    _requeue_cut_off(study, echo)

    def complete():
        return len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))

    echo(f"tune: {complete()} of {spec['trials']} trials done")

    def objective(trial):
        params = {**spec["fixed"], **_suggest(trial, spec["space"])}
        trial_dir = os.path.join(out_dir, "trials", params_key(params))
        trial.set_user_attr("dir", os.path.relpath(trial_dir, out_dir))
        results, runs = run_and_check(trial_dir, spec["scenarios"], spec["seeds"], params,
                                      spec["runner"], workers, dask_local)
        held, ise, total = objectives(results, runs)
        vi = runs[runs["controller"] == "VIC+IFC"]
        trial.set_user_attr("total", total)
        trial.set_user_attr("relative_effort", float(vi["relative_effort"].mean()))
        trial.set_user_attr("efficiency", float(vi["efficiency"].mean()))
        trial.set_user_attr("failing", sorted({f"{r['id']}@{r['scenario']}" for r in results
                                               if not claims_mod.held_everywhere(r)}))
        lead = ""
        if spec["human_leads"]:
            failing = premise_failures(trial_dir, runs, spec["scenarios"], params)
            trial.set_user_attr("premise_failures", len(failing))
            trial.set_constraint("premise_failures", len(failing))  # feasible when 0
            lead = f", the human leads {'everywhere' if not failing else 'not: '}" + (
                f"{len(failing)} condition(s) fail" if failing else "")
        echo(f"tune: trial {trial.number}: {held}/{total} claims held, ISE(VIC+IFC) "
             f"{ise:.4g}{lead}")
        return held, ise

    try:
        # one trial at a time, each with the sampler of its place in the sequence
        for _ in range(spec["trials"] - complete()):
            study.sampler = _sampler(spec, _drawn(study))
            trial = study.ask()
            try:
                values = objective(trial)
            except ConfigError as exc:  # a run failed: the trial fails, the study goes on
                study.tell(trial, state=TrialState.FAIL)
                echo(f"tune: trial {trial.number} failed: {exc}")
                continue
            except KeyboardInterrupt:
                trial.set_user_attr("interrupted", True)
                study.tell(trial, state=TrialState.FAIL)
                echo(f"tune: trial {trial.number} interrupted: its finished runs are kept, "
                     "the trial is not scored; rerun the same command to resume")
                raise
            except BaseException:
                study.tell(trial, state=TrialState.FAIL)
                raise
            study.tell(trial, values)
    finally:
        write_trials_csv(study, os.path.join(out_dir, "trials.csv"))
    best = choose(study, spec["human_leads"])
    plot_study(study, out_dir, spec)
    return heldout_check(spec, out_dir, best, workers, dask_local, echo)


def write_trials_csv(study, path):
    rows = []
    for t in study.trials:
        row = {"number": t.number, "state": t.state.name,
               "claims_held": t.values[0] if t.values else math.nan,
               "ise_vic_ifc": t.values[1] if t.values else math.nan, **t.params,
               **{k: (json.dumps(v) if isinstance(v, list) else v)
                  for k, v in t.user_attrs.items()}}
        rows.append(row)
    pd.DataFrame(rows).to_csv(path, index=False)


def choose(study, human_leads=False):
    """The complete trial with the most claims held, then the lowest ISE; with
    ``human_leads``, among the trials where the human leads (none: a ConfigError)."""
    from optuna.trial import TrialState

    done = [t for t in study.trials if t.state == TrialState.COMPLETE]
    if not done:
        raise ConfigError("no trial of the study completed; see the trial directories")
    if human_leads:
        done = [t for t in done if t.user_attrs.get("premise_failures") == 0]
        if not done:
            raise ConfigError("no trial of the study has the human leading everywhere "
                              "(premise_failures in trials.csv); widen [space] or run more "
                              "trials")
    return min(done, key=lambda t: (-t.values[0], t.values[1]))


def plot_study(study, out_dir, spec):
    import optuna
    from optuna.trial import TrialState

    from .plots import new_figure

    done = [t for t in study.trials if t.state == TrialState.COMPLETE]
    fig = new_figure((10, 4))
    ax1, ax2 = fig.subplots(1, 2)
    held = [t.values[0] for t in done]
    ise = [t.values[1] for t in done]
    sc = ax1.scatter(ise, held, c=[t.number for t in done], cmap="viridis", s=18)
    ax1.set_xscale("log")
    ax1.set_xlabel("mean ISE of VIC+IFC (m²·s)")
    ax1.set_ylabel(f"claims held on every seed (of {done[0].user_attrs.get('total', '?')})")
    ax1.set_title("trade-off: claims held vs ISE")
    fig.colorbar(sc, ax=ax1, label="trial")
    ax2.scatter([t.user_attrs.get("efficiency", np.nan) for t in done],
                [t.user_attrs.get("relative_effort", np.nan) for t in done], c=held,
                cmap="plasma", s=18)
    ax2.axhline(1.0, color="grey", lw=0.8, ls="--")
    ax2.set_xlabel("efficiency of VIC+IFC (3.8)")
    ax2.set_ylabel("E_h / E_r of VIC+IFC")
    ax2.set_title("relative effort vs efficiency (colour: claims held)")
    fig.savefig(os.path.join(out_dir, "tradeoff.png"), dpi=110)

    names, values = [], []
    if len(done) >= 4:
        try:
            imp = optuna.importance.get_param_importances(
                study, target=lambda t: -t.values[0],
                evaluator=optuna.importance.PedAnovaImportanceEvaluator())
            names, values = list(imp), list(imp.values())
        except (ValueError, RuntimeError, ImportError):
            names = []
    fig = new_figure((6, 0.4 * max(len(names), 3) + 1.2))
    ax = fig.subplots()
    ax.barh(names[::-1], values[::-1], color="tab:blue")
    ax.set_xlabel("importance for the claims held (PED-ANOVA)")
    ax.set_title("parameter importances")
    fig.savefig(os.path.join(out_dir, "importances.png"), dpi=110)


def heldout_check(spec, out_dir, best, workers=None, dask_local=False, echo=print):
    """Chosen trial and defaults on the tuning scenarios (heldout_seeds) and the held-out ones."""
    chosen = {**spec["fixed"], **{k: v for k, v in best.params.items()}}
    chosen = {k: (float(f"{v:.3g}") if isinstance(v, float) else v) for k, v in chosen.items()}
    sections, summary = [], {}
    for label, params in (("chosen", chosen), ("defaults", dict(spec["fixed"]))):
        for group, scenarios in (("tuning", spec["scenarios"]), ("heldout", spec["heldout"])):
            if not scenarios:
                continue
            d = os.path.join(out_dir, "check", f"{label}-{group}")
            results, runs = run_and_check(d, scenarios, spec["heldout_seeds"], params,
                                          spec["runner"], workers, dask_local)
            held, on_mean, total = claims_mod.summary_counts(results)
            summary[f"{label}/{group}"] = {"held_every_seed": held, "held_on_mean": on_mean,
                                           "total": total}
            lead = []
            if spec["human_leads"]:
                failing = premise_failures(d, runs, scenarios, params)
                summary[f"{label}/{group}"]["premise_failures"] = len(failing)
                lead = [f"Conditions of the premise (docs/who-leads.md) that fail: "
                        f"{len(failing)} of {len(CONDITIONS) * len(runs)}.", ""]
            echo(f"tune: {label} on {group} scenarios: {held}/{total} claims held on every "
                 f"seed, {on_mean} on the mean")
            sections += [f"## {label} parameters, {group} scenarios "
                         f"({spec['heldout_seeds']} seeds)", "",
                         f"Held on the mean and every seed: {held} of {total}; on the mean: "
                         f"{on_mean} of {total}.", "", *lead, claims_mod.markdown(results), ""]
    text = ["# Tuning study: held-out check", "",
            f"Chosen: trial {best.number} ({best.values[0]:.0f} claims held on every tuning "
            f"seed, ISE(VIC+IFC) {best.values[1]:.4g}).", "", "```",
            json.dumps(chosen, indent=2), "```", "", "```", json.dumps(summary, indent=2),
            "```", "", *sections]
    path = os.path.join(out_dir, "heldout.md")
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("\n".join(text))
    with open(os.path.join(out_dir, "heldout.json"), "w", encoding="utf-8") as fh:
        json.dump({"chosen": chosen, "trial": best.number, "summary": summary}, fh, indent=2)
    return path
