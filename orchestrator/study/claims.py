"""The claim catalogue: every qualitative claim of Chapters 4 and 5, as measurable statements.

Each ``Claim`` has the figure it rests on, a short quote, and the statement the
code checks: a metric, a comparison, and for the hedged words of the text a
number (``SLIGHT``, ``SAME``, ``SIGNIFICANT``, ``MUCH``, ``SMALL_SHARE`` below).
:func:`evaluate` checks every claim on a metric table of runs, for any scenario
names: per-scenario claims in each scenario, cross-scenario claims (Figure 4.7)
on every pair of scenarios ordered by the complexity of the reference
(:func:`jerk_cost`, the Flash and Hogan cost the thesis cites for its trajectories;
the less complex one plays the thesis's scenario 1, the more complex one its
scenario 2), each on the means and seed by seed (runs of the same seed, and grid
point, paired). A claim that does not hold stays in the results with its numbers.

Every internal-force claim reads ``F_int_avg_241``, (3.5) with the internal force of
(2.41) (the thesis: "the internal force in our approach is calculated as (2.41)");
``catalogue(F_INT_240)`` gives the same claims on the symmetric (2.40), ``F_int_avg``.

Three claims need the time series, not the metric CSV (:func:`timeseries_metrics`):
the overshoot of Figure 4.1, the lag of the robot's force behind the human's of
Figure 4.4, and the share of the moving time in agreement (Chapter 4's "in agreement
most of the time"). They are checked on the runs whose time series the caller has
added as these columns; otherwise "n/a".

``python -m orchestrator.study.claims --write docs/claims.md`` runs the default
batch (in process) and rewrites the verdict section of docs/claims.md.
"""

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

# What the hedged words mean, as relative changes of a metric's mean.
SLIGHT = 0.10  # "slightly higher": higher by more than 0 and at most 10 %
SAME = 0.10  # "not much change": within +-10 %
SIGNIFICANT = 0.10  # "significantly lower": lower by at least 10 %
MUCH = 1.5  # "much higher reduction": at least 1.5 times the other reduction
SMALL_SHARE = 0.5  # "its contribution to VIC is small": less than half of that to SIC

F_INT = "F_int_avg_241"  # the internal force the claims read: (3.5) with F_int of (2.41)
F_INT_240 = "F_int_avg"  # (3.5) with the symmetric (2.40), the second reading (docs/claims.md)
TS_METRICS = ("overshoot", "force_lag", "agreement")
MAX_LAG = 1.0  # s; the search range of force_lag
MOST = 0.5  # "most of the time": more than half


@dataclass(frozen=True)
class Claim:
    id: str
    figure: str
    quote: str
    statement: str
    metrics: tuple
    check: object  # per scenario: check(get) -> bool; cross: check(get_slow, get_fast) -> bool
    detail: object  # the same arguments -> a short text with the numbers
    cross: bool = False


def _rel(a, b):
    return a / b - 1.0


def _at_most(a, b, r):
    """a / b - 1 <= r, decided on a against b (1 + r): clean numbers on the boundary
    (11 against 10 for r = 10 %) decide as the words say, not by the rounding of a / b."""
    if b == 0.0:
        raise ZeroDivisionError("relative change of a zero base")
    return a <= b * (1.0 + r) if b > 0.0 else a >= b * (1.0 + r)


def _at_least(a, b, r):
    """a / b - 1 >= r (see ``_at_most``)."""
    if b == 0.0:
        raise ZeroDivisionError("relative change of a zero base")
    return a >= b * (1.0 + r) if b > 0.0 else a <= b * (1.0 + r)


def _lt(metric, a, b, by=0.0, word=None):
    """a's metric below b's (by at least ``by`` relative: on the boundary it holds)."""
    def check(g):
        va, vb = g(a, metric), g(b, metric)
        return _at_most(va, vb, -by) if by else va < vb

    def detail(g):
        va, vb = g(a, metric), g(b, metric)
        return f"{a} {va:.4g} vs {b} {vb:.4g} ({_rel(va, vb):+.1%})"
    extra = f" by at least {by:.0%}" if by else ""
    return (metric,), check, detail, f"{metric}: {a} < {b}{extra}" + (f" ({word})" if word else "")


def _extreme(metric, c, pick):
    def check(g):
        values = g.all(metric)
        if len(values) < 2 or c not in values:
            return None
        others = [v for k, v in values.items() if k != c]  # a tie is no "lowest"
        return all(values[c] < v for v in others) if pick == "min" else all(
            values[c] > v for v in others)

    def detail(g):
        values = g.all(metric)
        return ", ".join(f"{k} {v:.4g}" for k, v in sorted(values.items(), key=lambda kv: kv[1]))
    word = "lowest" if pick == "min" else "highest"
    return (metric,), check, detail, f"{metric}: {word} under {c} of the controllers run"


def _slightly_higher(metric, a, b):
    def check(g):
        va, vb = g(a, metric), g(b, metric)
        return _rel(va, vb) > 0.0 and _at_most(va, vb, SLIGHT)
    _, _, detail, _ = _lt(metric, a, b)
    return ((metric,), check, detail,
            f"{metric}: {a} above {b} by more than 0 and at most {SLIGHT:.0%}")


def _about_same(metric, a, b):
    def check(g):
        va, vb = g(a, metric), g(b, metric)
        return _at_least(va, vb, -SAME) and _at_most(va, vb, SAME)
    _, _, detail, _ = _lt(metric, a, b)
    return (metric,), check, detail, f"{metric}: {a} within +-{SAME:.0%} of {b}"


def _reduction(g, metric, base, other):
    return 1.0 - g(other, metric) / g(base, metric)


def _small_ifc_gain(metric):
    def check(g):
        return _reduction(g, metric, "VIC", "VIC+IFC") < SMALL_SHARE * _reduction(
            g, metric, "SIC", "SIC+IFC")

    def detail(g):
        return (f"IFC lowers VIC's by {_reduction(g, metric, 'VIC', 'VIC+IFC'):.1%}, "
                f"SIC's by {_reduction(g, metric, 'SIC', 'SIC+IFC'):.1%}")
    return ((metric,), check, detail, f"{metric}: IFC's relative reduction on VIC below "
            f"{SMALL_SHARE:g} x its reduction on SIC")


def _change(before, after):
    """The relative change from ``before`` to ``after`` as "−22.2 %" (a true minus sign)."""
    if not before:
        return f"{after - before:+.4g} (from 0)"
    return f"{100.0 * (after - before) / abs(before):+.1f} %".replace("-", "\u2212")


def _much_larger_reduction(metric):
    def check(g):
        return (g("SIC", metric) - g("VIC", metric)) >= MUCH * (
            g("SIC", metric) - g("SIC+IFC", metric)) > 0.0

    def detail(g):
        return (f"{_change(g('SIC', metric), g('VIC', metric))} (SIC → VIC), "
                f"{_change(g('SIC', metric), g('SIC+IFC', metric))} (SIC → SIC+IFC)")
    return ((metric,), check, detail, f"{metric}: SIC -> VIC reduction at least {MUCH:g} x "
            "the SIC -> SIC+IFC reduction")


def _below(metric, c, limit):
    def check(g):
        return g(c, metric) < limit

    def detail(g):
        return f"{c} {g(c, metric):.4g}"
    return (metric,), check, detail, f"{metric}: {c} below {limit:g}"


def _above(metric, c, limit, word=None):
    def check(g):
        return g(c, metric) > limit

    def detail(g):
        return f"{c} {g(c, metric):.4g}"
    return ((metric,), check, detail,
            f"{metric}: {c} above {limit:g}" + (f" ({word})" if word else ""))


def _much_higher_when_more_complex(metric, c):
    def check(slow, fast):  # a zero in the less complex scenario has no ratio: n/a
        return _at_least(fast(c, metric), slow(c, metric), MUCH - 1.0)

    def detail(slow, fast):
        return (f"{c} {slow(c, metric):.4g} -> {fast(c, metric):.4g} "
                f"(x{fast(c, metric) / slow(c, metric):.2f})")
    return ((metric,), check, detail, f"{metric} under {c}: more complex scenario at least "
            f"{MUCH:g} x the less complex (much higher)")


def _higher_when_faster(metric, c):
    def check(slow, fast):
        return fast(c, metric) > slow(c, metric)

    def detail(slow, fast):
        return f"{c} {slow(c, metric):.4g} -> {fast(c, metric):.4g}"
    return (metric,), check, detail, f"{metric} under {c}: more complex scenario > less complex"


def _ratio_higher_when_faster(metric, num, den):
    def check(slow, fast):
        return fast(num, metric) / fast(den, metric) > slow(num, metric) / slow(den, metric)

    def detail(slow, fast):
        return (f"{num}/{den} {slow(num, metric) / slow(den, metric):.3f} -> "
                f"{fast(num, metric) / fast(den, metric):.3f}")
    return ((metric,), check, detail, f"{metric}: {num}/{den} (normalised by {den}) more "
            "complex scenario > less complex")


def _reduction_larger_when_faster(metric, base):
    ifc = base + "+IFC"

    def check(slow, fast):
        return _reduction(fast, metric, base, ifc) > _reduction(slow, metric, base, ifc)

    def detail(slow, fast):
        return (f"{_reduction(slow, metric, base, ifc):.1%} -> "
                f"{_reduction(fast, metric, base, ifc):.1%}")
    return ((metric,), check, detail, f"{metric}: IFC's relative reduction of {base}'s, "
            "more complex scenario > less complex")


def _claim(id, figure, quote, made, cross=False):
    metrics, check, detail, statement = made
    return Claim(id, figure, quote, statement, metrics, check, detail, cross)


def catalogue(f_int=F_INT):
    """The claims, with the internal-force claims on ``f_int`` (F_INT, or F_INT_240 for the
    symmetric (2.40) reading that docs/claims.md shows beside it)."""
    return (
        _claim("4.1-overshoot", "4.1", "the overshoot amplitudes are higher under SIC compared to "
               "that of VIC", _lt("overshoot", "VIC", "SIC")),
        _claim("4.2-ise-vic", "4.2", "the positional errors under SIC are significantly higher "
               "than that of VIC", _lt("ISE", "VIC", "SIC", SIGNIFICANT, "significantly")),
        _claim("4.2-itse-vic", "4.2", "the positional errors under SIC are significantly higher "
               "than that of VIC", _lt("ITSE", "VIC", "SIC", SIGNIFICANT, "significantly")),
        _claim("4.2-ise-ifc-sic", "4.2", "IFC also contributes to the reduction of ISE and ITSE",
               _lt("ISE", "SIC+IFC", "SIC")),
        _claim("4.2-itse-ifc-sic", "4.2", "IFC also contributes to the reduction of ISE and ITSE",
               _lt("ITSE", "SIC+IFC", "SIC")),
        _claim("4.2-ise-ifc-vic", "4.2", "IFC also contributes to the reduction of ISE and ITSE",
               _lt("ISE", "VIC+IFC", "VIC")),
        _claim("4.2-itse-ifc-vic", "4.2", "IFC also contributes to the reduction of ISE and ITSE",
               _lt("ITSE", "VIC+IFC", "VIC")),
        _claim("4.2-ise-ifc-small", "4.2", "but its contribution to VIC is small",
               _small_ifc_gain("ISE")),
        _claim("4.2-itse-ifc-small", "4.2", "but its contribution to VIC is small",
               _small_ifc_gain("ITSE")),
        _claim("4.2-itse-best", "4.2", "among the 4 controllers, the performance of VIC+IFC is the "
               "best in terms of ITSE", _extreme("ITSE", "VIC+IFC", "min")),
        _claim("4.3-fh-vic", "4.3", "the average forces of both the human operator and the robot "
               "are reduced under VIC compared to SIC", _lt("F_h_avg", "VIC", "SIC")),
        _claim("4.3-fr-vic", "4.3", "the average forces of both the human operator and the robot "
               "are reduced under VIC compared to SIC", _lt("F_r_avg", "VIC", "SIC")),
        _claim("4.3-fh-vic-significant", "4.3", "the average forces applied by the collaborating "
               "partners are reduced significantly under VIC",
               _lt("F_h_avg", "VIC", "SIC", SIGNIFICANT, "significantly")),
        _claim("4.3-fr-vic-significant", "4.3", "the average forces applied by the collaborating "
               "partners are reduced significantly under VIC",
               _lt("F_r_avg", "VIC", "SIC", SIGNIFICANT, "significantly")),
        _claim("4.3-fh-ifc-sic", "4.3", "SIC+IFC reduces the average forces applied by the "
               "partners on the table when compared to using SIC alone",
               _lt("F_h_avg", "SIC+IFC", "SIC")),
        _claim("4.3-fr-ifc-sic", "4.3", "SIC+IFC reduces the average forces applied by the "
               "partners on the table when compared to using SIC alone",
               _lt("F_r_avg", "SIC+IFC", "SIC")),
        _claim("4.3-fh-vic-ifc-same", "4.3", "there is not much change in the average forces "
               "of the "
               "human operator and the robot when the controller is changed from the VIC to "
               "VIC+IFC", _about_same("F_h_avg", "VIC+IFC", "VIC")),
        _claim("4.3-fr-vic-ifc-same", "4.3", "there is not much change in the average forces "
               "of the "
               "human operator and the robot when the controller is changed from the VIC to "
               "VIC+IFC", _about_same("F_r_avg", "VIC+IFC", "VIC")),
        _claim("4.3-fint-highest-sic", "4.3", "The amount of disagreement between the human "
               "operator and the robot is the highest under SIC", _extreme(f_int, "SIC", "max")),
        _claim("4.3-fint-ifc-sic", "4.3", "IFC reduces the disagreement to some extent",
               _lt(f_int, "SIC+IFC", "SIC")),
        _claim("4.3-fint-vic-below-sic-ifc", "4.3", "Moreover, VIC further reduces the "
               "disagreement", _lt(f_int, "VIC", "SIC+IFC")),
        _claim("4.3-fint-lowest-vic-ifc", "4.3", "the least disagreement between the collaborating "
               "partners is observed under VIC+IFC", _extreme(f_int, "VIC+IFC", "min")),
        _claim("4.4-lag", "4.4", "the forces applied by the robot to the table under SIC are "
               "delayed", _lt("force_lag", "VIC", "SIC")),
        _claim("4.4-fint-vic-significant", "4.4", "the average internal force ... under VIC is "
               "significantly less than that of SIC",
               _lt(f_int, "VIC", "SIC", SIGNIFICANT, "significantly")),
        _claim("4.4-fint-ifc-vic", "4.4", "the addition of IFC further reduces the disagreements "
               "(conflicts)", _lt(f_int, "VIC+IFC", "VIC")),
        _claim("4.5-eh-highest-sic", "4.5", "the energies spent by the human operator and the "
               "robot "
               "are highest under SIC", _extreme("E_h", "SIC", "max")),
        _claim("4.5-er-highest-sic", "4.5", "the energies spent by the human operator and the "
               "robot "
               "are highest under SIC", _extreme("E_r", "SIC", "max")),
        _claim("4.5-eh-ifc-sic", "4.5", "The addition of IFC to SIC (i.e. SIC+IFC) reduces the "
               "energy spent by the partners", _lt("E_h", "SIC+IFC", "SIC")),
        _claim("4.5-er-ifc-sic", "4.5", "The addition of IFC to SIC (i.e. SIC+IFC) reduces the "
               "energy spent by the partners", _lt("E_r", "SIC+IFC", "SIC")),
        _claim("4.5-eh-vic-much", "4.5", "but using VIC leads to much higher reduction",
               _much_larger_reduction("E_h")),
        _claim("4.5-er-vic-much", "4.5", "but using VIC leads to much higher reduction",
               _much_larger_reduction("E_r")),
        _claim("4.5-eh-vic-below-sic-ifc", "4.5", "but using VIC leads to much higher reduction",
               _lt("E_h", "VIC", "SIC+IFC")),
        _claim("4.5-er-vic-below-sic-ifc", "4.5", "but using VIC leads to much higher reduction",
               _lt("E_r", "VIC", "SIC+IFC")),
        _claim("4.5-eh-vic-ifc-slightly", "4.5", "the addition of IFC to VIC (i.e. VIC+IFC) "
               "slightly "
               "increases the effort made by the human operator and the robot",
               _slightly_higher("E_h", "VIC+IFC", "VIC")),
        _claim("4.5-er-vic-ifc-slightly", "4.5", "the addition of IFC to VIC (i.e. VIC+IFC) "
               "slightly "
               "increases the effort made by the human operator and the robot",
               _slightly_higher("E_r", "VIC+IFC", "VIC")),
        _claim("4.6a-relative-lowest", "4.6a", "the relative effort made by the human operator is "
               "the lowest under VIC+IFC", _extreme("relative_effort", "VIC+IFC", "min")),
        _claim("4.6a-human-less-work", "4.6a", "the human operator performs less work compared to "
               "the robot under VIC+IFC", _below("relative_effort", "VIC+IFC", 1.0)),
        _claim("4.6b-efficiency-best", "4.6b", "VIC+IFC scheme has the highest task efficiency",
               _extreme("efficiency", "VIC+IFC", "max")),
        *(_claim(f"4.7-fint-harder-{c}", "4.7", "As the task gets more complex, ... the conflict "
                 "between the robot and the human operator tends to increase",
                 _higher_when_faster(f_int, c), cross=True)
          for c in ("SIC", "VIC", "SIC+IFC", "VIC+IFC")),
        _claim("4.7-vic-copes-less", "4.7", "VIC itself cannot handle these conflicts by itself "
               "alone as efficiently as the previous scenario",
               _ratio_higher_when_faster(f_int, "VIC", "SIC"), cross=True),
        _claim("4.7-ifc-more-significant", "4.7", "as the task gets more complicated, the "
               "contribution of IFC in the reduction of internal forces become more significant "
               "under VIC+IFC", _reduction_larger_when_faster(f_int, "VIC"), cross=True),
        _claim("5-total-effort-slightly", "5", "this scheme (VIC + IFC) increases the total effort "
               "made by the collaborating partners slightly",
               _slightly_higher("E_total", "VIC+IFC", "VIC")),
        _claim("5-conflicts", "5", "it further reduces the conflicts",
               _lt(f_int, "VIC+IFC", "VIC")),
        _claim("5-efficiency", "5", "and improves the task efficiency",
               _lt("efficiency", "VIC", "VIC+IFC")),
        _claim("4-agreement-vic", "4", "In VIC, since the human intention is estimated at each "
               "time step during the task execution, the partners are in agreement most of "
               "the time", _above("agreement", "VIC", MOST, "most of the time")),
        *(_claim(f"4.7-vic-better-{m}", "4.7", "Up to now, VIC seems to perform better than SIC "
                 "and SIC+IFC", _lt(m, "VIC", "SIC+IFC"))
          for m in ("ISE", "ITSE", "F_h_avg", "F_r_avg")),
        _claim("4.7-vic-better-efficiency-sic", "4.7", "Up to now, VIC seems to perform better "
               "than SIC and SIC+IFC", _lt("efficiency", "SIC", "VIC")),
        _claim("4.7-vic-better-efficiency-sic-ifc", "4.7", "Up to now, VIC seems to perform "
               "better than SIC and SIC+IFC", _lt("efficiency", "SIC+IFC", "VIC")),
        *(_claim(f"4.7-conflicts-much-higher-{c}", "4.7", "since the conflicts are much higher "
                 "in the second scenario", _much_higher_when_more_complex(f_int, c), cross=True)
          for c in ("SIC", "VIC", "SIC+IFC", "VIC+IFC")),
    )


CLAIMS = catalogue()
BY_ID = {c.id: c for c in CLAIMS}
assert len(BY_ID) == len(CLAIMS)


# ---------------------------------------------------------------------------
# metrics from the time series

def timeseries_metrics(df):
    """{"overshoot": m, "force_lag": s, "agreement": 1} of one run's time series.

    overshoot: the mean, over the reference's moves, of the largest excursion of x
    beyond the move's end point in the direction of the move, over the whole move: from
    its start to the start of the next (0 when x stops short). force_lag: the shift
    tau in [-MAX_LAG, MAX_LAG] that maximises the correlation of F_h(t) with the
    robot's actual force F_r(t + tau) (positive: the robot follows the human).
    agreement: the share of the moving time (the samples where v_des != 0, each force
    held over the step that ends there) in which F_h F_r > 0.
    """
    t = df["time"].to_numpy(dtype=float)
    x = df["plant.x"].to_numpy(dtype=float)
    x_des = df["plant.x_des"].to_numpy(dtype=float)
    moving = np.abs(df["plant.v_des"].to_numpy(dtype=float)) > 1e-9
    edges = np.flatnonzero(np.diff(moving.astype(int)))
    starts = [i + 1 for i in edges if not moving[i]] if not moving[0] else [0] + [
        i + 1 for i in edges if not moving[i]]
    ends = [i + 1 for i in edges if moving[i]]
    overshoots = []
    for k, s in enumerate(starts):
        later = [e for e in ends if e > s]
        if not later:
            break
        e = later[0]
        nxt = starts[k + 1] if k + 1 < len(starts) else len(t)
        direction = math.copysign(1.0, x_des[e] - x_des[s])
        overshoots.append(max(0.0, float(np.max(direction * (x[s:nxt] - x_des[e])))))
    F_h = df["plant.F_h"].to_numpy(dtype=float)[1:]
    F_r = df["plant.F_r_act"].to_numpy(dtype=float)[1:]
    h = float(np.median(np.diff(t)))
    n = min(int(round(MAX_LAG / h)), len(F_h) - 2)
    best, lag = -np.inf, 0.0
    for k in range(-n, n + 1):
        a, b = (F_h[:len(F_h) - k], F_r[k:]) if k >= 0 else (F_h[-k:], F_r[:len(F_r) + k])
        if np.std(a) == 0.0 or np.std(b) == 0.0:
            continue
        c = float(np.corrcoef(a, b)[0, 1])
        if c > best:
            best, lag = c, k * h
    in_move = moving[1:]
    agree = (F_h * F_r > 0.0)[in_move]
    return {"overshoot": float(np.mean(overshoots)) if overshoots else float("nan"),
            "force_lag": lag,
            "agreement": float(np.mean(agree)) if len(agree) else float("nan")}


# ---------------------------------------------------------------------------
# evaluation

class _Getter:
    """get(controller, metric) over one row of values; raises KeyError when absent."""

    def __init__(self, values):
        self.values = values  # {(metric, controller): value}

    def __call__(self, controller, metric):
        value = self.values.get((metric, controller), float("nan"))
        if not np.isfinite(value):
            raise KeyError((metric, controller))
        return float(value)

    def all(self, metric):
        return {c: float(v) for (m, c), v in self.values.items() if m == metric and np.isfinite(v)}


def _decide(fn, *getters):
    try:
        out = fn(*getters)
    except (KeyError, ZeroDivisionError):
        return None
    return None if out is None else bool(out)


def _detail(fn, *getters):
    try:
        return fn(*getters)
    except (KeyError, ZeroDivisionError):
        return "n/a"


def prepare(runs):
    """The ok runs with the derived column E_total = E_h + E_r (and relative_effort)."""
    runs = runs[runs["status"] == "ok"].copy() if "status" in runs else runs.copy()
    runs["E_total"] = runs["E_h"] + runs["E_r"]
    if "relative_effort" not in runs:
        runs["relative_effort"] = runs["E_h"] / runs["E_r"]
    return runs


def _pivot(runs, scenario, metrics):
    """(mean getter, {pairing key: getter}) of one scenario."""
    sub = runs[runs["scenario"] == scenario]
    metrics = [m for m in metrics if m in sub.columns]
    grid = [c for c in sub.columns if str(c).startswith(("plant.", "controller."))
            and str(c) != "plant.seed" and sub[c].nunique(dropna=False) > 1]
    means = sub.groupby("controller")[metrics].mean()
    mean_values = {(m, c): means.loc[c, m] for c in means.index for m in metrics}
    per = {}
    for key, rows in sub.groupby(["seed", *grid], dropna=False):  # an unset value pairs too
        g = rows.groupby("controller")[metrics].mean()
        per[key] = _Getter({(m, c): g.loc[c, m] for c in g.index for m in metrics})
    return _Getter(mean_values), per


def order_by_speed(scenarios, speeds):
    """Scenario pairs (lower, higher) by a number per scenario (``speeds``: {scenario: value},
    the complexity ``jerk_cost`` or any other measure); equal values are no pair."""
    known = sorted((s for s in scenarios if s in speeds), key=lambda s: speeds[s])
    return [(a, b) for i, a in enumerate(known) for b in known[i + 1:] if speeds[b] > speeds[a]]


def jerk_cost(source):
    """The complexity of a scenario's reference: its integrated squared jerk, m^2/s^5.

    Flash and Hogan's measure of smoothness, which the thesis cites for its minimum-jerk
    trajectories: a minimum-jerk segment of length D and duration T costs 720 D^2 / T^5
    (the integral of (D/T^3 (60 - 360 s + 360 s^2))^2 over the segment), and the cost of a
    scenario is the sum over its segments. It grows with the number of moves and
    reversals as well as with their speed: scenario1 3.25, scenario2 150 (docs/claims.md).
    """
    from plant_fmu.core.scenario import load_scenario

    wp = load_scenario(str(source)).waypoints
    return float(sum(720.0 * (b[1] - a[1]) ** 2 / (b[0] - a[0]) ** 5
                     for a, b in zip(wp[:-1], wp[1:], strict=True)))


def peak_speed(source, n=4001):
    """Peak |v_des| of a loadable scenario source (name, path, inline)."""
    from plant_fmu.core.scenario import load_scenario

    sc = load_scenario(str(source))
    return max(abs(sc.reference(t)[1]) for t in np.linspace(0.0, sc.duration, n))


def evaluate(runs, speeds=None, claims=CLAIMS):
    """Check every claim; returns a list of result dicts.

    ``runs``: rows with scenario, controller, seed and metric columns (and, for the
    time-series claims, the ``TS_METRICS`` columns). ``speeds``: {scenario: the measure
    that orders scenarios for the cross-scenario claims} (the callers give ``jerk_cost``;
    missing: those claims are skipped).
    A result: id, figure, quote, statement, scenario (a name, or "LESS -> MORE"),
    mean (True/False/None), held and total (seeds where it holds / is decidable),
    detail (numbers on the means).
    """
    runs = prepare(runs)
    scenarios = list(dict.fromkeys(runs["scenario"]))
    metrics = sorted({m for c in claims for m in c.metrics})
    tables = {s: _pivot(runs, s, metrics) for s in scenarios}
    out = []
    for claim in claims:
        if claim.cross:
            for slow, fast in order_by_speed(scenarios, speeds or {}):
                (m1, p1), (m2, p2) = tables[slow], tables[fast]
                per = [_decide(claim.check, p1[k], p2[k]) for k in p1 if k in p2]
                out.append(_result(claim, f"{slow} -> {fast}",
                                   _decide(claim.check, m1, m2), per,
                                   _detail(claim.detail, m1, m2)))
            continue
        for s in scenarios:
            mean, per = tables[s]
            out.append(_result(claim, s, _decide(claim.check, mean),
                               [_decide(claim.check, g) for g in per.values()],
                               _detail(claim.detail, mean)))
    return out


def _result(claim, scenario, mean, per_seed, detail):
    decided = [h for h in per_seed if h is not None]
    return {"id": claim.id, "figure": claim.figure, "quote": claim.quote,
            "statement": claim.statement, "scenario": scenario, "mean": mean,
            "held": sum(decided), "total": len(decided), "detail": detail}


def verdict(result):
    if result["mean"] is None:
        return "n/a"
    word = "holds" if result["mean"] else "**does not hold**"
    return f"{word} ({result['held']}/{result['total']} seeds)"


def held_everywhere(result):
    """Holds on the mean and on every seed (the tuning study's notion of 'held')."""
    return bool(result["mean"]) and result["held"] == result["total"] > 0


def markdown(results):
    """The results as markdown tables: per-scenario claims, then cross-scenario ones."""
    scenarios = list(dict.fromkeys(r["scenario"] for r in results if "->" not in r["scenario"]))
    per = [r for r in results if "->" not in r["scenario"]]
    cross = [r for r in results if "->" in r["scenario"]]
    lines = ["| claim | figure | statement | " + " | ".join(scenarios) + " |",
             "|" + " --- |" * (3 + len(scenarios))]
    by_id = {}
    for r in per:
        by_id.setdefault(r["id"], {})[r["scenario"]] = r
    for cid, cells in by_id.items():
        first = next(iter(cells.values()))
        row = [f"`{cid}`", first["figure"], first["statement"]]
        row += [f"{verdict(cells[s])}: {cells[s]['detail']}" if s in cells else "n/a"
                for s in scenarios]
        lines.append("| " + " | ".join(row) + " |")
    if cross:
        lines += ["", "| claim | figure | statement | less -> more complex | verdict |",
                  "| --- | --- | --- | --- | --- |"]
        lines += [f"| `{r['id']}` | {r['figure']} | {r['statement']} | {r['scenario']} | "
                  f"{verdict(r)}: {r['detail']} |" for r in cross]
    return "\n".join(lines)


def catalogue_markdown(claims=CLAIMS):
    """Every claim with its figure and quote (the catalogue itself)."""
    lines = ["| claim | figure | quote | measurable statement |", "| --- | --- | --- | --- |"]
    lines += [f"| `{c.id}` | {c.figure} | \"{c.quote}\" | {c.statement}"
              + (" (cross-scenario)" if c.cross else "") + " |" for c in claims]
    return "\n".join(lines)


def summary_counts(results):
    """(held on mean and every seed, held on the mean, total decidable) over all results."""
    decidable = [r for r in results if r["mean"] is not None]
    return (sum(held_everywhere(r) for r in decidable), sum(bool(r["mean"]) for r in decidable),
            len(decidable))


def add_timeseries_metrics(runs, series_by_run_id):
    """``runs`` with overshoot/force_lag columns from {run_id: time-series DataFrame}."""
    runs = runs.copy()
    for col in TS_METRICS:
        runs[col] = np.nan
    for run_id, df in series_by_run_id.items():
        values = timeseries_metrics(df)
        mask = runs["run_id"].astype(str) == str(run_id)
        for col in TS_METRICS:
            runs.loc[mask, col] = values[col]
    return runs


def to_frame(results):
    return pd.DataFrame(results)
