"""The claim engine (orchestrator.study.claims) tested by construction.

Every shipped claim has a row in ``READINGS``: the thesis quote and the measurable
statement it is read as (a predicate kind, the metric, the controllers and the
threshold, written out here as numbers, not taken from claims.py). For each row the
shipped claim is evaluated on synthetic metric tables whose answer the row decides:
on both sides of the threshold and on the boundary itself. A claim added to
claims.py without a row here, a row without a claim, a quote changed on one side
only, or a threshold or comparison changed in claims.py fails a test by name.
"""

import math

import numpy as np
import pandas as pd
import pytest

from orchestrator.study import claims

CONTROLLERS = ("SIC", "VIC", "SIC+IFC", "VIC+IFC")
NUDGE = 1e-9  # relative: "just past" / "just short of" a threshold

# -- the readings: thesis quote -> measurable statement ---------------------------------
#
# (kind, arguments), kinds:
#   lower m a b by        a's m below b's by at least `by` (by = 0: strictly below)
#   slightly m a b s      a's m above b's by more than 0 and at most s (relative)
#   same m a b s          a's m within +-s (relative) of b's
#   small_gain m share    IFC's relative reduction of m on VIC < share x its reduction on SIC
#   much m k              SIC -> VIC reduction of m at least k x the SIC -> SIC+IFC one (> 0)
#   lowest / highest m c  c's m strictly below / above every other controller's
#   below m c limit       c's m strictly below limit
#   above m c limit       c's m strictly above limit
#   harder m c            (cross) c's m higher in the more complex scenario
#   harder_ratio m n d    (cross) n's m / d's m higher in the more complex scenario
#   harder_reduction m b  (cross) IFC's relative reduction of b's m larger in the more complex
#   much_harder m c k     (cross) c's m in the more complex scenario at least k x the other's
#
# "More complex" is the larger integrated squared jerk of the reference (claims.jerk_cost,
# docs/claims.md); the internal force is (3.5) with F_int of (2.41), the column FINT.

FINT = "F_int_avg_241"  # (2.41); the symmetric (2.40) is the second column "F_int_avg"

Q42_SIG = "the positional errors under SIC are significantly higher than that of VIC"
Q42_IFC = "IFC also contributes to the reduction of ISE and ITSE"
Q42_SMALL = "but its contribution to VIC is small"
Q43_VIC = ("the average forces of both the human operator and the robot are reduced under VIC "
           "compared to SIC")
Q43_SIG = "the average forces applied by the collaborating partners are reduced significantly " \
          "under VIC"
Q43_IFC = ("SIC+IFC reduces the average forces applied by the partners on the table when "
           "compared to using SIC alone")
Q43_SAME = ("there is not much change in the average forces of the human operator and the robot "
            "when the controller is changed from the VIC to VIC+IFC")
Q45_HIGH = "the energies spent by the human operator and the robot are highest under SIC"
Q45_IFC = "The addition of IFC to SIC (i.e. SIC+IFC) reduces the energy spent by the partners"
Q45_MUCH = "but using VIC leads to much higher reduction"
Q45_SLIGHT = ("the addition of IFC to VIC (i.e. VIC+IFC) slightly increases the effort made by "
              "the human operator and the robot")
Q47_HARDER = ("As the task gets more complex, ... the conflict between the robot and the human "
              "operator tends to increase")
Q4_AGREE = ("In VIC, since the human intention is estimated at each time step during the task "
            "execution, the partners are in agreement most of the time")
Q47_BETTER = "Up to now, VIC seems to perform better than SIC and SIC+IFC"
Q47_MUCH = "since the conflicts are much higher in the second scenario"

READINGS = {
    "4.1-overshoot": ("the overshoot amplitudes are higher under SIC compared to that of VIC",
                      ("lower", "overshoot", "VIC", "SIC", 0.0)),
    "4.2-ise-vic": (Q42_SIG, ("lower", "ISE", "VIC", "SIC", 0.10)),
    "4.2-itse-vic": (Q42_SIG, ("lower", "ITSE", "VIC", "SIC", 0.10)),
    "4.2-ise-ifc-sic": (Q42_IFC, ("lower", "ISE", "SIC+IFC", "SIC", 0.0)),
    "4.2-itse-ifc-sic": (Q42_IFC, ("lower", "ITSE", "SIC+IFC", "SIC", 0.0)),
    "4.2-ise-ifc-vic": (Q42_IFC, ("lower", "ISE", "VIC+IFC", "VIC", 0.0)),
    "4.2-itse-ifc-vic": (Q42_IFC, ("lower", "ITSE", "VIC+IFC", "VIC", 0.0)),
    "4.2-ise-ifc-small": (Q42_SMALL, ("small_gain", "ISE", 0.5)),
    "4.2-itse-ifc-small": (Q42_SMALL, ("small_gain", "ITSE", 0.5)),
    "4.2-itse-best": ("among the 4 controllers, the performance of VIC+IFC is the best in terms "
                      "of ITSE", ("lowest", "ITSE", "VIC+IFC")),
    "4.3-fh-vic": (Q43_VIC, ("lower", "F_h_avg", "VIC", "SIC", 0.0)),
    "4.3-fr-vic": (Q43_VIC, ("lower", "F_r_avg", "VIC", "SIC", 0.0)),
    "4.3-fh-vic-significant": (Q43_SIG, ("lower", "F_h_avg", "VIC", "SIC", 0.10)),
    "4.3-fr-vic-significant": (Q43_SIG, ("lower", "F_r_avg", "VIC", "SIC", 0.10)),
    "4.3-fh-ifc-sic": (Q43_IFC, ("lower", "F_h_avg", "SIC+IFC", "SIC", 0.0)),
    "4.3-fr-ifc-sic": (Q43_IFC, ("lower", "F_r_avg", "SIC+IFC", "SIC", 0.0)),
    "4.3-fh-vic-ifc-same": (Q43_SAME, ("same", "F_h_avg", "VIC+IFC", "VIC", 0.10)),
    "4.3-fr-vic-ifc-same": (Q43_SAME, ("same", "F_r_avg", "VIC+IFC", "VIC", 0.10)),
    "4.3-fint-highest-sic": ("The amount of disagreement between the human operator and the "
                             "robot is the highest under SIC", ("highest", FINT, "SIC")),
    "4.3-fint-ifc-sic": ("IFC reduces the disagreement to some extent",
                         ("lower", FINT, "SIC+IFC", "SIC", 0.0)),
    "4.3-fint-vic-below-sic-ifc": ("Moreover, VIC further reduces the disagreement",
                                   ("lower", FINT, "VIC", "SIC+IFC", 0.0)),
    "4.3-fint-lowest-vic-ifc": ("the least disagreement between the collaborating partners is "
                                "observed under VIC+IFC", ("lowest", FINT, "VIC+IFC")),
    "4.4-lag": ("the forces applied by the robot to the table under SIC are delayed",
                ("lower", "force_lag", "VIC", "SIC", 0.0)),
    "4.4-fint-vic-significant": ("the average internal force ... under VIC is significantly "
                                 "less than that of SIC",
                                 ("lower", FINT, "VIC", "SIC", 0.10)),
    "4.4-fint-ifc-vic": ("the addition of IFC further reduces the disagreements (conflicts)",
                         ("lower", FINT, "VIC+IFC", "VIC", 0.0)),
    "4.5-eh-highest-sic": (Q45_HIGH, ("highest", "E_h", "SIC")),
    "4.5-er-highest-sic": (Q45_HIGH, ("highest", "E_r", "SIC")),
    "4.5-eh-ifc-sic": (Q45_IFC, ("lower", "E_h", "SIC+IFC", "SIC", 0.0)),
    "4.5-er-ifc-sic": (Q45_IFC, ("lower", "E_r", "SIC+IFC", "SIC", 0.0)),
    "4.5-eh-vic-much": (Q45_MUCH, ("much", "E_h", 1.5)),
    "4.5-er-vic-much": (Q45_MUCH, ("much", "E_r", 1.5)),
    "4.5-eh-vic-below-sic-ifc": (Q45_MUCH, ("lower", "E_h", "VIC", "SIC+IFC", 0.0)),
    "4.5-er-vic-below-sic-ifc": (Q45_MUCH, ("lower", "E_r", "VIC", "SIC+IFC", 0.0)),
    "4.5-eh-vic-ifc-slightly": (Q45_SLIGHT, ("slightly", "E_h", "VIC+IFC", "VIC", 0.10)),
    "4.5-er-vic-ifc-slightly": (Q45_SLIGHT, ("slightly", "E_r", "VIC+IFC", "VIC", 0.10)),
    "4.6a-relative-lowest": ("the relative effort made by the human operator is the lowest "
                             "under VIC+IFC", ("lowest", "relative_effort", "VIC+IFC")),
    "4.6a-human-less-work": ("the human operator performs less work compared to the robot "
                             "under VIC+IFC", ("below", "relative_effort", "VIC+IFC", 1.0)),
    "4.6b-efficiency-best": ("VIC+IFC scheme has the highest task efficiency",
                             ("highest", "efficiency", "VIC+IFC")),
    **{f"4.7-fint-harder-{c}": (Q47_HARDER, ("harder", FINT, c)) for c in CONTROLLERS},
    "4.7-vic-copes-less": ("VIC itself cannot handle these conflicts by itself alone as "
                           "efficiently as the previous scenario",
                           ("harder_ratio", FINT, "VIC", "SIC")),
    "4.7-ifc-more-significant": ("as the task gets more complicated, the contribution of IFC in "
                                 "the reduction of internal forces become more significant "
                                 "under VIC+IFC", ("harder_reduction", FINT, "VIC")),
    "5-total-effort-slightly": ("this scheme (VIC + IFC) increases the total effort made by the "
                                "collaborating partners slightly",
                                ("slightly", "E_total", "VIC+IFC", "VIC", 0.10)),
    "5-conflicts": ("it further reduces the conflicts",
                    ("lower", FINT, "VIC+IFC", "VIC", 0.0)),
    "5-efficiency": ("and improves the task efficiency",
                     ("lower", "efficiency", "VIC", "VIC+IFC", 0.0)),
    "4-agreement-vic": (Q4_AGREE, ("above", "agreement", "VIC", 0.5)),
    **{f"4.7-vic-better-{m}": (Q47_BETTER, ("lower", m, "VIC", "SIC+IFC", 0.0))
       for m in ("ISE", "ITSE", "F_h_avg", "F_r_avg")},
    "4.7-vic-better-efficiency-sic": (Q47_BETTER, ("lower", "efficiency", "SIC", "VIC", 0.0)),
    "4.7-vic-better-efficiency-sic-ifc": (Q47_BETTER,
                                          ("lower", "efficiency", "SIC+IFC", "VIC", 0.0)),
    **{f"4.7-conflicts-much-higher-{c}": (Q47_MUCH, ("much_harder", FINT, c, 1.5))
       for c in CONTROLLERS},
}
CROSS_KINDS = ("harder", "harder_ratio", "harder_reduction", "much_harder")

# hedge words of a quote and the readings they allow
HEDGES = {
    "significantly": lambda k, a: k == "lower" and a[-1] == 0.10,
    "slightly": lambda k, a: k == "slightly",
    "not much change": lambda k, a: k == "same",
    "highest": lambda k, a: k == "highest",
    "lowest": lambda k, a: k == "lowest",
    "the least": lambda k, a: k == "lowest",
    "the best": lambda k, a: k == "lowest",
    "much higher reduction": lambda k, a: k in ("much", "lower"),
    "more complex": lambda k, a: k in CROSS_KINDS,
    "more complicated": lambda k, a: k in CROSS_KINDS,
    "most of the time": lambda k, a: k == "above" and a[-1] == 0.5,
    "much higher in the second scenario": lambda k, a: k == "much_harder" and a[-1] == 1.5,
    "perform better than sic and sic+ifc": lambda k, a: k == "lower" and "VIC" in a[1:3],
}


# -- the cases each reading decides ------------------------------------------------------

def _lower_cases(m, a, b, by):
    vb = 10.0
    edge = vb * (1.0 - by)
    cases = [("just past the threshold", {a: edge * (1 - NUDGE), b: vb}, True),
             ("just short of the threshold", {a: edge * (1 + NUDGE), b: vb}, False),
             ("half", {a: 0.5 * vb, b: vb}, True),
             ("higher", {a: 2.0 * vb, b: vb}, False)]
    if by:
        cases += [("exactly at the threshold: 'at least'", {a: edge, b: vb}, True),
                  ("clean numbers on the threshold", {a: 9.0, b: 10.0}, True),
                  ("lower, by less than the threshold", {a: 9.5, b: 10.0}, False),
                  ("higher by the threshold", {a: 11.0, b: 10.0}, False)]
    else:
        cases += [("equal is not lower", {a: vb, b: vb}, False)]
    return cases


def _slightly_cases(m, a, b, s):
    vb = 10.0
    edge = vb * (1.0 + s)
    return [("exactly at the threshold: 'at most'", {a: edge, b: vb}, True),
            ("clean numbers on the threshold", {a: 11.0, b: 10.0}, True),
            ("just past the threshold", {a: edge * (1 + NUDGE), b: vb}, False),
            ("just above equal", {a: vb * (1 + NUDGE), b: vb}, True),
            ("equal is not higher", {a: vb, b: vb}, False),
            ("lower", {a: 9.0, b: vb}, False),
            ("much higher", {a: 20.0, b: vb}, False)]


def _same_cases(m, a, b, s):
    vb = 10.0
    return [("equal", {a: vb, b: vb}, True),
            ("exactly s above", {a: vb * (1 + s), b: vb}, True),
            ("exactly s below", {a: vb * (1 - s), b: vb}, True),
            ("clean numbers above", {a: 11.0, b: 10.0}, True),
            ("clean numbers below", {a: 9.0, b: 10.0}, True),
            ("just past above", {a: vb * (1 + s) * (1 + NUDGE), b: vb}, False),
            ("just past below", {a: vb * (1 - s) * (1 - NUDGE), b: vb}, False),
            ("double", {a: 2 * vb, b: vb}, False)]


def _small_gain_cases(m, share):
    # SIC 8 -> SIC+IFC 6 is a 25 % reduction; VIC 8 -> VIC+IFC 8 (1 - r) a reduction r
    def table(vic_ifc, sic_ifc=6.0):
        return {"SIC": 8.0, "SIC+IFC": sic_ifc, "VIC": 8.0, "VIC+IFC": vic_ifc}
    edge = 8.0 * (1.0 - share * 0.25)
    return [("exactly share x: not 'small'", table(edge), False),
            ("clean numbers, exactly half", {"SIC": 10.0, "SIC+IFC": 8.0, "VIC": 10.0,
                                             "VIC+IFC": 9.0}, False),
            ("just below share x", table(edge * (1 + NUDGE)), True),
            ("just above share x", table(edge * (1 - NUDGE)), False),
            ("IFC raises VIC's", table(9.0), True),
            ("IFC lowers VIC's as much as SIC's", table(6.0), False)]


def _much_cases(m, k):
    def table(vic, sic_ifc=8.0):
        return {"SIC": 10.0, "SIC+IFC": sic_ifc, "VIC": vic, "VIC+IFC": 5.0}
    edge = 10.0 - k * 2.0
    return [("exactly k x: 'at least'", table(edge), True),
            ("just short of k x", table(edge + 1e-6), False),
            ("far beyond k x", table(1.0), True),
            ("k x a reduction below one", {"SIC": 10.0, "SIC+IFC": 9.5, "VIC": 10.0 - 0.5 * k,
                                           "VIC+IFC": 5.0}, True),
            ("IFC reduces nothing", table(1.0, sic_ifc=10.0), False),
            ("IFC raises it", table(1.0, sic_ifc=11.0), False),
            ("VIC raises it", table(12.0), False)]


def _extreme_cases(m, c, pick):
    sign = 1.0 if pick == "lowest" else -1.0
    others = [x for x in CONTROLLERS if x != c]

    def table(best, rest):
        return {c: 10.0 + sign * best, **{o: 10.0 + sign * r for o, r in zip(others, rest,
                                                                               strict=True)}}
    return [("strictly the best", table(-1.0, (0.0, 1.0, 2.0)), True),
            ("the best by a hair", table(-NUDGE, (0.0, 1.0, 2.0)), True),
            ("tied with another", table(0.0, (0.0, 1.0, 2.0)), False),
            ("tied with the last one in the table", table(0.0, (2.0, 1.0, 0.0)), False),
            ("second", table(0.5, (0.0, 1.0, 2.0)), False),
            ("the worst", table(3.0, (0.0, 1.0, 2.0)), False),
            ("the better of two", {c: 10.0 - sign, others[0]: 10.0}, True),
            ("the worse of two", {c: 10.0 + sign, others[0]: 10.0}, False),
            ("alone: nothing to compare with", {c: 10.0}, None)]


def _below_cases(m, c, limit):
    return [("at the limit", {c: limit}, False),
            ("just below", {c: limit * (1 - NUDGE)}, True),
            ("just above", {c: limit * (1 + NUDGE)}, False),
            ("far below", {c: 0.5 * limit}, True)]


def _above_cases(m, c, limit):
    return [("at the limit: 'more than'", {c: limit}, False),
            ("just above", {c: limit * (1 + NUDGE)}, True),
            ("just below", {c: limit * (1 - NUDGE)}, False),
            ("all of it", {c: 2.0 * limit}, True),
            ("none of it", {c: 0.0}, False)]


def _harder_cases(m, c):
    return [("equal", ({c: 10.0}, {c: 10.0}), False),
            ("just higher", ({c: 10.0}, {c: 10.0 * (1 + NUDGE)}), True),
            ("lower", ({c: 10.0}, {c: 9.0}), False)]


def _harder_ratio_cases(m, num, den):
    less = {num: 4.0, den: 8.0}  # ratio 0.5
    return [("same ratio", (less, {num: 5.0, den: 10.0}), False),
            ("ratio just higher", (less, {num: 5.0 * (1 + NUDGE), den: 10.0}), True),
            ("ratio higher, the numerator lower", (less, {num: 3.0, den: 5.0}), True),
            ("ratio lower, both higher", (less, {num: 5.0, den: 12.0}), False)]


def _harder_reduction_cases(m, base):
    ifc = base + "+IFC"
    less = {base: 8.0, ifc: 6.0}  # 25 %
    return [("same reduction", (less, {base: 8.0, ifc: 6.0}), False),
            ("same reduction, other scale", (less, {base: 16.0, ifc: 12.0}), False),
            ("just larger", (less, {base: 8.0, ifc: 6.0 * (1 - NUDGE)}), True),
            ("smaller", (less, {base: 8.0, ifc: 6.5}), False),
            ("larger, absolute drop smaller", (less, {base: 2.0, ifc: 1.0}), True)]


def _much_harder_cases(m, c, k):
    less = {c: 10.0}
    edge = 10.0 * k
    return [("exactly k x: 'at least'", (less, {c: edge}), True),
            ("clean numbers, exactly k x", ({c: 2.0}, {c: 2.0 * k}), True),
            ("just short of k x", (less, {c: edge * (1 - NUDGE)}), False),
            ("just past k x", (less, {c: edge * (1 + NUDGE)}), True),
            ("higher, but less than k x", (less, {c: 10.0 + 0.5 * (edge - 10.0)}), False),
            ("equal", (less, {c: 10.0}), False),
            ("lower", (less, {c: 5.0}), False),
            ("none in either: no ratio", ({c: 0.0}, {c: 0.0}), None),
            ("none in the less complex one: no ratio", ({c: 0.0}, {c: 1.0}), None)]


CASES = {"lower": _lower_cases, "slightly": _slightly_cases, "same": _same_cases,
         "small_gain": _small_gain_cases, "much": _much_cases,
         "lowest": lambda m, c: _extreme_cases(m, c, "lowest"),
         "highest": lambda m, c: _extreme_cases(m, c, "highest"),
         "below": _below_cases, "above": _above_cases, "harder": _harder_cases,
         "harder_ratio": _harder_ratio_cases, "harder_reduction": _harder_reduction_cases,
         "much_harder": _much_harder_cases}


# -- synthetic metric tables ---------------------------------------------------------------

def runs_table(metric, per_scenario, seeds=(0, 1)):
    """A metric table: {scenario: {controller: value}}, the same value for every seed."""
    rows = []
    for scenario, values in per_scenario.items():
        for controller, value in values.items():
            for seed in seeds:
                row = {"scenario": scenario, "controller": controller, "seed": seed,
                       "status": "ok", "E_h": 1.0, "E_r": 1.0}
                if metric == "E_total":  # E_total = E_h + E_r (claims.prepare)
                    row["E_h"] = row["E_r"] = value / 2.0
                else:
                    row[metric] = value
                rows.append(row)
    return pd.DataFrame(rows)


# Two references whose complexity (claims.jerk_cost, 720 D^2 / T^5 per segment) the cross
# claims order by: one move of 1 m in 2 s (22.5 m^2/s^5, peak 0.94 m/s), and 0.2 m in 0.5 s
# (921.6 m^2/s^5, peak only 0.75 m/s: by peak speed it would be the less complex one).
LESS_COMPLEX = "[[0, 0], [2, 1]]"
MORE_COMPLEX = "[[0, 0], [0.5, 0.2]]"


def complexity(**sources):
    """{scenario: jerk cost of its reference}, as the report and the tuning study give it."""
    return {name: claims.jerk_cost(src) for name, src in sources.items()}


def judge(claim, values):
    """(mean verdict, held, total) of one claim on a synthetic table."""
    if claim.cross:
        less, more = values
        runs = runs_table(claim.metrics[0], {"less": less, "more": more})
        results = claims.evaluate(runs, speeds=complexity(less=LESS_COMPLEX, more=MORE_COMPLEX),
                                  claims=(claim,))
    else:
        runs = runs_table(claim.metrics[0], {"s": values})
        results = claims.evaluate(runs, claims=(claim,))
    (r,) = results
    return r["mean"], r["held"], r["total"]


def reading_cases():
    for cid, (_, (kind, *args)) in READINGS.items():
        for label, values, expected in CASES[kind](*args):
            yield pytest.param(cid, values, expected, id=f"{cid}: {label}")


# -- the tests -------------------------------------------------------------------------------

def test_every_claim_has_a_reading_and_every_reading_a_claim():
    shipped = [c.id for c in claims.CLAIMS]
    missing = [cid for cid in shipped if cid not in READINGS]
    assert not missing, (f"claims without a reading in tests/test_claims_engine.py READINGS: "
                         f"{missing}; add a row (quote, measurable statement) for each")
    stale = sorted(set(READINGS) - set(shipped))
    assert not stale, f"READINGS rows for claims no longer in claims.py: {stale}"


@pytest.mark.parametrize("cid", sorted(READINGS))
def test_reading_matches_the_claim(cid):
    """The row's quote, metric, kind and cross flag are the claim's."""
    if cid not in claims.BY_ID:
        pytest.fail(f"{cid} is no longer a claim: drop its READINGS row")
    claim = claims.BY_ID[cid]
    quote, (kind, metric, *_) = READINGS[cid]
    assert claim.quote == quote, f"{cid}: the quote changed; update its READINGS row"
    assert claim.metrics == (metric,)
    assert claim.cross == (kind in CROSS_KINDS)
    assert claim.statement.startswith(metric)


@pytest.mark.parametrize("cid", sorted(READINGS))
def test_hedge_words_are_read_as_their_predicate(cid):
    quote, (kind, *args) = READINGS[cid]
    for word, allowed in HEDGES.items():
        if word in quote.lower() and not (word == "significantly" and kind != "lower"):
            assert allowed(kind, args), f"{cid}: {word!r} in the quote but read as {kind} {args}"
    if kind == "lower" and args[-1]:
        assert "significantly" in quote, f"{cid}: a 10 % margin the quote does not ask for"


@pytest.mark.parametrize(("cid", "values", "expected"), list(reading_cases()))
def test_shipped_claim_decides_as_its_reading(cid, values, expected):
    if cid not in claims.BY_ID:
        pytest.fail(f"{cid} is no longer a claim: drop its READINGS row")
    mean, held, total = judge(claims.BY_ID[cid], values)
    assert mean is expected
    if expected is None:
        assert total == 0
    else:  # every seed carries the same table: each seed decides as the mean
        assert (held, total) == ((2 if expected else 0), 2)


@pytest.mark.parametrize("kind", sorted(CASES))
def test_every_predicate_kind_is_exercised(kind):
    """Each kind has cases on both answers (and is the reading of a shipped claim)."""
    rows = [args for _, (k, *args) in READINGS.values() if k == kind]
    assert rows, f"no shipped claim reads as {kind}"
    answers = {expected for _, _, expected in CASES[kind](*rows[0])}
    assert {True, False} <= answers


def test_the_hedge_constants_are_the_readings():
    """The statements print the thresholds the readings use."""
    assert (claims.SLIGHT, claims.SAME, claims.SIGNIFICANT, claims.MUCH,
            claims.SMALL_SHARE) == (0.10, 0.10, 0.10, 1.5, 0.5)
    assert claims.BY_ID["4.2-ise-vic"].statement == \
        "ISE: VIC < SIC by at least 10% (significantly)"


# -- the engine around the predicates --------------------------------------------------------

def test_seeds_are_judged_one_by_one_and_the_mean_on_the_means():
    claim = claims.BY_ID["4.3-fh-vic"]  # F_h_avg: VIC < SIC
    rows = []
    for seed, (vic, sic) in enumerate(((1.0, 2.0), (3.0, 2.0), (1.0, 2.0))):
        for controller, value in (("VIC", vic), ("SIC", sic)):
            rows.append({"scenario": "s", "controller": controller, "seed": seed,
                         "status": "ok", "E_h": 1.0, "E_r": 1.0, "F_h_avg": value})
    (r,) = claims.evaluate(pd.DataFrame(rows), claims=(claim,))
    assert (r["mean"], r["held"], r["total"]) == (True, 2, 3)  # means 5/3 < 2
    assert claims.verdict(r) == "holds (2/3 seeds)"
    assert not claims.held_everywhere(r)
    assert claims.summary_counts([r]) == (0, 1, 1)
    rows[2]["F_h_avg"] = 100.0  # seed 1's VIC now drags the mean above SIC
    (r,) = claims.evaluate(pd.DataFrame(rows), claims=(claim,))
    assert (r["mean"], r["held"], r["total"]) == (False, 2, 3)
    assert claims.verdict(r) == "**does not hold** (2/3 seeds)"


def test_failed_runs_do_not_count():
    claim = claims.BY_ID["4.3-fh-vic"]
    runs = runs_table("F_h_avg", {"s": {"VIC": 1.0, "SIC": 2.0}})
    bad = runs.iloc[[0]].assign(status="failed", F_h_avg=1e9, seed=7)
    (r,) = claims.evaluate(pd.concat([runs, bad]), claims=(claim,))
    assert (r["mean"], r["held"], r["total"]) == (True, 2, 2)


def test_a_missing_metric_is_not_applicable_not_false():
    claim = claims.BY_ID["4.3-fh-vic"]
    runs = runs_table("F_h_avg", {"s": {"VIC": 1.0}})  # no SIC run
    (r,) = claims.evaluate(runs, claims=(claim,))
    assert (r["mean"], r["total"], r["detail"]) == (None, 0, "n/a")
    assert claims.verdict(r) == "n/a"
    runs = runs_table("F_h_avg", {"s": {"VIC": 1.0, "SIC": float("nan")}})
    (r,) = claims.evaluate(runs, claims=(claim,))
    assert r["mean"] is None
    assert claims.summary_counts([r]) == (0, 0, 0)


def test_a_zero_base_is_not_applicable():
    claim = claims.BY_ID["4.5-eh-vic-ifc-slightly"]  # E_h relative to VIC's
    (r,) = claims.evaluate(runs_table("E_h", {"s": {"VIC+IFC": 1.0, "VIC": 0.0}}),
                           claims=(claim,))
    assert r["mean"] is None and r["detail"] == "n/a"


def test_cross_claims_pair_scenarios_by_jerk_cost_not_by_name_nor_peak_speed():
    claim = claims.BY_ID["4.7-fint-harder-SIC"]
    # the two references disagree: by peak speed LESS_COMPLEX would be the harder one
    assert claims.peak_speed(MORE_COMPLEX) < claims.peak_speed(LESS_COMPLEX)
    assert claims.jerk_cost(MORE_COMPLEX) > claims.jerk_cost(LESS_COMPLEX)
    runs = runs_table(FINT, {"b": {"SIC": 1.0}, "a": {"SIC": 2.0}})
    (r,) = claims.evaluate(runs, speeds=complexity(a=MORE_COMPLEX, b=LESS_COMPLEX),
                           claims=(claim,))
    assert r["scenario"] == "b -> a" and r["mean"] is True
    (r,) = claims.evaluate(runs, speeds=complexity(a=LESS_COMPLEX, b=MORE_COMPLEX),
                           claims=(claim,))
    assert r["scenario"] == "a -> b" and r["mean"] is False
    (r,) = claims.evaluate(runs, speeds={"a": 2.0, "b": 1.0}, claims=(claim,))
    assert r["scenario"] == "b -> a" and r["mean"] is True  # by the number given, any measure
    assert claims.evaluate(runs, speeds={"a": 1.0, "b": 1.0}, claims=(claim,)) == []
    assert claims.evaluate(runs, claims=(claim,)) == []  # no speeds: skipped
    assert claims.order_by_speed(["x", "y", "z", "w"], {"x": 3, "y": 1, "z": 2}) == [
        ("y", "z"), ("y", "x"), ("z", "x")]


def test_cross_claims_pair_runs_seed_by_seed():
    claim = claims.BY_ID["4.7-fint-harder-VIC"]
    rows = []
    for scenario, values in (("less", (1.0, 5.0)), ("more", (2.0, 4.0))):
        for seed, v in enumerate(values):
            rows.append({"scenario": scenario, "controller": "VIC", "seed": seed,
                         "status": "ok", "E_h": 1.0, "E_r": 1.0, FINT: v})
    (r,) = claims.evaluate(pd.DataFrame(rows),
                           speeds=complexity(less=LESS_COMPLEX, more=MORE_COMPLEX),
                           claims=(claim,))
    assert (r["mean"], r["held"], r["total"]) == (False, 1, 2)  # means 3 -> 3; seed 0 up


def test_prepare_derives_total_and_relative_effort():
    runs = claims.prepare(pd.DataFrame({"E_h": [1.0, 3.0], "E_r": [4.0, 2.0]}))
    assert runs["E_total"].tolist() == [5.0, 5.0]
    assert runs["relative_effort"].tolist() == [0.25, 1.5]
    given = claims.prepare(pd.DataFrame({"E_h": [1.0], "E_r": [4.0], "relative_effort": [9.0]}))
    assert given["relative_effort"].tolist() == [9.0]


def test_markdown_lists_every_result_in_its_table():
    claim, cross = claims.BY_ID["4.3-fh-vic"], claims.BY_ID["4.7-fint-harder-SIC"]
    runs = pd.concat([runs_table("F_h_avg", {"s1": {"VIC": 1.0, "SIC": 2.0},
                                            "s2": {"VIC": 3.0, "SIC": 2.0}}),
                      runs_table(FINT, {"s1": {"SIC": 1.0}, "s2": {"SIC": 2.0}})])
    results = claims.evaluate(runs, speeds={"s1": 1.0, "s2": 2.0}, claims=(claim, cross))
    text = claims.markdown(results)
    assert ("| `4.3-fh-vic` | 4.3 | F_h_avg: VIC < SIC | holds (2/2 seeds): VIC 1 vs SIC 2 "
            "(-50.0%) | **does not hold** (0/2 seeds): VIC 3 vs SIC 2 (+50.0%) |") in text
    assert ("| `4.7-fint-harder-SIC` | 4.7 | F_int_avg_241 under SIC: more complex scenario > "
            "less complex | s1 -> s2 | holds (2/2 seeds): SIC 1 -> 2 |") in text
    catalogue = claims.catalogue_markdown()
    assert all(f"| `{c.id}` | {c.figure} | \"{c.quote}\" |" in catalogue for c in claims.CLAIMS)


# -- the time-series claims -------------------------------------------------------------------

H = 0.01


def _series(overshoots, lag_steps, n=1200, seed=3):
    """A run's series: moves of x_des with x going beyond each end by a known amount, and
    F_r the human's force ``lag_steps`` samples later."""
    t = np.arange(n + 1) * H
    x_des = np.zeros_like(t)
    v_des = np.zeros_like(t)
    x = np.zeros_like(t)
    moves = [(1.0, 2.0, 0.0, 1.0), (5.0, 6.0, 1.0, 0.2), (8.0, 9.0, 0.2, 0.7)]
    for t0, t1, a, b in moves:
        inside = (t >= t0) & (t < t1)
        s = (t[inside] - t0) / (t1 - t0)
        x_des[inside] = a + (b - a) * s
        v_des[inside] = (b - a) / (t1 - t0)
        x_des[t >= t1] = b
    x[:] = x_des
    for (_, t1, a, b), beyond in zip(moves, overshoots, strict=True):
        after = (t >= t1) & (t < t1 + 2.0)
        x[after] += beyond * math.copysign(1.0, b - a) * np.sin(np.pi * (t[after] - t1) / 2.0)
    rng = np.random.default_rng(seed)
    smooth = np.convolve(rng.normal(size=n + 400), np.ones(25) / 25, mode="same")[200:]
    F_h = smooth[:n + 1]
    F_r = np.roll(smooth, lag_steps)[:n + 1] * 2.0 + 0.3
    return pd.DataFrame({"time": t, "plant.x": x, "plant.x_des": x_des, "plant.v_des": v_des,
                         "plant.F_h": F_h, "plant.F_r_act": F_r})


@pytest.mark.parametrize("lag_steps", [0, 7, 23, -5])
def test_timeseries_metrics_measure_the_known_overshoot_and_lag(lag_steps):
    m = claims.timeseries_metrics(_series((0.05, 0.02, 0.0), lag_steps))
    assert m["overshoot"] == pytest.approx((0.05 + 0.02 + 0.0) / 3, abs=1e-4)
    assert m["force_lag"] == pytest.approx(lag_steps * H, abs=1e-12)


def test_stopping_short_is_no_overshoot():
    m = claims.timeseries_metrics(_series((-0.05, -0.02, -0.1), 0))
    assert m["overshoot"] == 0.0


def test_timeseries_claims_on_added_columns():
    series = {"r-vic": _series((0.01, 0.01, 0.01), 3), "r-sic": _series((0.04, 0.03, 0.05), 9)}
    runs = pd.DataFrame([
        {"run_id": "r-vic", "scenario": "s", "controller": "VIC", "seed": 0, "status": "ok",
         "E_h": 1.0, "E_r": 1.0},
        {"run_id": "r-sic", "scenario": "s", "controller": "SIC", "seed": 0, "status": "ok",
         "E_h": 1.0, "E_r": 1.0}])
    with_ts = claims.add_timeseries_metrics(runs, series)
    assert with_ts["force_lag"].tolist() == pytest.approx([0.03, 0.09], abs=1e-12)
    by = {r["id"]: r for r in claims.evaluate(
        with_ts, claims=(claims.BY_ID["4.1-overshoot"], claims.BY_ID["4.4-lag"]))}
    assert (by["4.1-overshoot"]["mean"], by["4.4-lag"]["mean"]) == (True, True)
    series["r-vic"] = _series((0.01, 0.01, 0.01), 12)  # VIC's robot now lags more
    with_ts = claims.add_timeseries_metrics(runs, series)
    (lag,) = claims.evaluate(with_ts, claims=(claims.BY_ID["4.4-lag"],))
    assert lag["mean"] is False


# -- the readings built through the catalogue's own factories --------------------------------

FACTORIES = {
    "lower": lambda m, a, b, by: (claims._lt(m, a, b, by, "significantly") if by
                                  else claims._lt(m, a, b)),
    "slightly": lambda m, a, b, s: claims._slightly_higher(m, a, b),
    "same": lambda m, a, b, s: claims._about_same(m, a, b),
    "small_gain": lambda m, share: claims._small_ifc_gain(m),
    "much": lambda m, k: claims._much_larger_reduction(m),
    "lowest": lambda m, c: claims._extreme(m, c, "min"),
    "highest": lambda m, c: claims._extreme(m, c, "max"),
    "below": claims._below,
    "above": lambda m, c, limit: claims._above(m, c, limit, "most of the time"),
    "harder": claims._higher_when_faster,
    "harder_ratio": claims._ratio_higher_when_faster,
    "harder_reduction": claims._reduction_larger_when_faster,
    "much_harder": lambda m, c, k: claims._much_higher_when_more_complex(m, c),
}


def built_from_reading(cid):
    quote, (kind, *args) = READINGS[cid]
    return claims._claim(cid, cid.split("-")[0], quote, FACTORIES[kind](*args),
                         cross=kind in CROSS_KINDS)


@pytest.mark.parametrize("cid", sorted(READINGS))
def test_the_reading_built_now_is_the_shipped_claim(cid):
    """The reading's predicate and threshold, built through claims.py's factories at test
    time, print the shipped claim's statement: the same comparison, the same numbers."""
    if cid not in claims.BY_ID:
        pytest.fail(f"{cid} is no longer a claim: drop its READINGS row")
    built, shipped = built_from_reading(cid), claims.BY_ID[cid]
    assert (built.id, built.figure, built.quote, built.statement, built.metrics, built.cross) \
        == (shipped.id, shipped.figure, shipped.quote, shipped.statement, shipped.metrics,
            shipped.cross)


def representative_cases():
    """The cases of one claim per distinct predicate and threshold (kind and numbers)."""
    seen = set()
    for param in reading_cases():
        cid = param.values[0]
        kind, *args = READINGS[cid][1]
        key = (kind, *[a for a in args if not isinstance(a, str)])
        if key in seen and seen_cid.get(key) != cid:
            continue
        seen.add(key)
        seen_cid.setdefault(key, cid)
        yield param


seen_cid = {}


@pytest.mark.parametrize(("cid", "values", "expected"), list(representative_cases()))
def test_the_reading_built_now_decides_as_written(cid, values, expected):
    mean, held, total = judge(built_from_reading(cid), values)
    assert mean is expected
    assert (held, total) == ((2 if expected else 0, 2) if expected is not None else (0, 0))


def _table_for(claim, values):
    if claim.cross:
        less, more = values
        return (runs_table(claim.metrics[0], {"less": less, "more": more}),
                complexity(less=LESS_COMPLEX, more=MORE_COMPLEX), (claim,))
    return runs_table(claim.metrics[0], {"s": values}), None, (claim,)


def test_details_show_the_numbers():
    def detail(claim, values):
        (r,) = claims.evaluate(*_table_for(claim, values))
        return r["detail"]

    lt = claims._claim("x", "x", "q", claims._lt("ISE", "VIC", "SIC", 0.1, "significantly"))
    assert lt.statement == "ISE: VIC < SIC by at least 10% (significantly)"
    assert detail(lt, {"VIC": 8.0, "SIC": 10.0}) == "VIC 8 vs SIC 10 (-20.0%)"
    ext = claims._claim("x", "x", "q", claims._extreme("ITSE", "VIC", "min"))
    assert detail(ext, {"SIC": 3.0, "VIC": 1.0, "VIC+IFC": 2.0}) == "VIC 1, VIC+IFC 2, SIC 3"
    assert claims._claim("x", "x", "q", claims._extreme("E_h", "SIC", "max")).statement == \
        "E_h: highest under SIC of the controllers run"
    small = claims._claim("x", "x", "q", claims._small_ifc_gain("ISE"))
    assert detail(small, {"SIC": 8.0, "SIC+IFC": 6.0, "VIC": 8.0, "VIC+IFC": 7.0}) == \
        "IFC lowers VIC's by 12.5%, SIC's by 25.0%"
    much = claims._claim("x", "x", "q", claims._much_larger_reduction("E_h"))
    assert detail(much, {"SIC": 10.0, "SIC+IFC": 8.0, "VIC": 7.0, "VIC+IFC": 5.0}) == \
        "−30.0 % (SIC → VIC), −20.0 % (SIC → SIC+IFC)"
    below = claims._claim("x", "x", "q", claims._below("relative_effort", "VIC+IFC", 1.0))
    assert detail(below, {"VIC+IFC": 0.25}) == "VIC+IFC 0.25"
    assert below.statement == "relative_effort: VIC+IFC below 1"
    faster = claims._claim("x", "x", "q", claims._higher_when_faster("F_int_avg", "SIC"), True)
    assert detail(faster, ({"SIC": 1.5}, {"SIC": 2.5})) == "SIC 1.5 -> 2.5"
    ratio = claims._claim("x", "x", "q",
                          claims._ratio_higher_when_faster("F_int_avg", "VIC", "SIC"), True)
    assert detail(ratio, ({"VIC": 1.0, "SIC": 4.0}, {"VIC": 3.0, "SIC": 4.0})) == \
        "VIC/SIC 0.250 -> 0.750"
    red = claims._claim("x", "x", "q", claims._reduction_larger_when_faster("F_int_avg", "VIC"),
                        True)
    assert detail(red, ({"VIC": 8.0, "VIC+IFC": 6.0}, {"VIC": 8.0, "VIC+IFC": 4.0})) == \
        "25.0% -> 50.0%"
    same = claims._claim("x", "x", "q", claims._about_same("F_h_avg", "VIC+IFC", "VIC"))
    assert same.statement == "F_h_avg: VIC+IFC within +-10% of VIC"
    assert detail(same, {"VIC+IFC": 10.5, "VIC": 10.0}) == "VIC+IFC 10.5 vs VIC 10 (+5.0%)"
    slightly = claims._claim("x", "x", "q", claims._slightly_higher("E_h", "VIC+IFC", "VIC"))
    assert slightly.statement == "E_h: VIC+IFC above VIC by more than 0 and at most 10%"
    assert detail(slightly, {"VIC+IFC": 10.5, "VIC": 10.0}) == "VIC+IFC 10.5 vs VIC 10 (+5.0%)"


# -- the engine's text and bookkeeping, exactly --------------------------------------------------

def test_held_everywhere_needs_the_mean_and_every_decided_seed():
    r = {"mean": True, "held": 1, "total": 1}
    assert claims.held_everywhere(r)
    assert not claims.held_everywhere({**r, "held": 0})
    assert not claims.held_everywhere({**r, "mean": False})
    assert not claims.held_everywhere({"mean": True, "held": 0, "total": 0})  # nothing decided
    assert claims.summary_counts([r, {"mean": None, "held": 0, "total": 0},
                                  {"mean": False, "held": 1, "total": 1}]) == (1, 1, 2)


@pytest.mark.parametrize(("a", "b", "r", "at_most", "at_least"), [
    (11.0, 10.0, 0.1, True, True), (9.0, 10.0, -0.1, True, True),
    (-11.0, -10.0, 0.1, True, True),  # a / b - 1 = +10 % on a negative base
    (-12.0, -10.0, 0.1, False, True), (-10.5, -10.0, 0.1, True, False),
    (-9.0, -10.0, 0.1, True, False), (1.05, 1.0, 0.1, True, False),
    (1.2, 1.0, 0.1, False, True), (-8.0, -10.0, -0.1, True, False),
])
def test_relative_comparisons_on_either_sign_of_base(a, b, r, at_most, at_least):
    assert claims._at_most(a, b, r) is at_most
    assert claims._at_least(a, b, r) is at_least
    assert (claims._rel(a, b) <= r + 1e-12) is at_most


def test_a_zero_base_has_no_relative_change():
    for f in (claims._at_most, claims._at_least):
        with pytest.raises(ZeroDivisionError):
            f(1.0, 0.0, 0.1)
        assert f(1.0, 1.0, 0.0) is True  # a base of one is an ordinary base


def test_the_getter_keeps_one_metric_and_only_finite_values():
    g = claims._Getter({("ITSE", "VIC"): 1.0, ("ITSE", "SIC"): float("nan"),
                        ("ISE", "SIC"): 0.5, ("ISE", "VIC+IFC"): float("inf")})
    assert g.all("ITSE") == {"VIC": 1.0}
    assert g.all("ISE") == {"SIC": 0.5}
    assert g("VIC", "ITSE") == 1.0
    for key in (("SIC", "ITSE"), ("VIC+IFC", "ISE"), ("VIC", "nope")):
        with pytest.raises(KeyError):
            g(*key)


def test_extremes_look_at_their_own_metric_only():
    """Two claims on two metrics in one evaluation: the getter holds both."""
    best, other = claims.BY_ID["4.2-itse-best"], claims.BY_ID["4.3-fh-vic"]
    rows = []
    for controller, itse, fh in (("VIC+IFC", 1.0, 9.0), ("SIC", 2.0, 0.1), ("VIC", 3.0, 0.2)):
        rows.append({"scenario": "s", "controller": controller, "seed": 0, "status": "ok",
                     "E_h": 1.0, "E_r": 1.0, "ITSE": itse, "F_h_avg": fh})
    by = {r["id"]: r for r in claims.evaluate(pd.DataFrame(rows), claims=(best, other))}
    assert by["4.2-itse-best"]["mean"] is True
    assert by["4.2-itse-best"]["detail"] == "VIC+IFC 1, SIC 2, VIC 3"


def _grid_rows(values):
    """Rows of F_h_avg over seeds 0, 1 and a grid column plant.M (and a constant
    controller.Ts, an all-NaN plant.note and plant.seed = seed)."""
    rows = []
    for seed in (0, 1):
        for M, (vic, sic) in values.items():
            for controller, v in (("VIC", vic), ("SIC", sic)):
                rows.append({"scenario": "s", "controller": controller, "seed": seed,
                             "status": "ok", "E_h": 1.0, "E_r": 1.0, "F_h_avg": v,
                             "plant.M": M, "plant.seed": seed, "controller.Ts": 0.01,
                             "plant.note": float("nan")})
    return pd.DataFrame(rows)


def test_grid_points_are_paired_like_seeds():
    claim = claims.BY_ID["4.3-fh-vic"]
    (r,) = claims.evaluate(_grid_rows({40.0: (1.0, 2.0), 50.0: (3.0, 2.0)}), claims=(claim,))
    assert (r["held"], r["total"]) == (2, 4)  # (seed, M) pairs: holds at M = 40 only
    runs = _grid_rows({40.0: (1.0, 2.0), float("nan"): (3.0, 2.0)})
    (r,) = claims.evaluate(runs, claims=(claim,))
    assert (r["held"], r["total"]) == (2, 4)  # an unset grid value is a grid point too
    runs = _grid_rows({40.0: (1.0, 2.0), 50.0: (3.0, 2.0)})
    runs = runs.rename(columns={"plant.M": "controller.Kp"})
    (r,) = claims.evaluate(runs, claims=(claim,))
    assert (r["held"], r["total"]) == (2, 4)
    runs = _grid_rows({40.0: (1.0, 2.0), 50.0: (3.0, 2.0)}).drop(columns="plant.M")
    runs["plant.seed"] = runs["seed"] + 100
    (r,) = claims.evaluate(runs, claims=(claim,))
    assert (r["held"], r["total"]) == (0, 2)  # plant.seed is the seed, not a grid axis


def test_markdown_is_the_documented_table():
    claim, cross = claims.BY_ID["4.3-fh-vic"], claims.BY_ID["4.7-fint-harder-SIC"]
    runs = pd.concat([runs_table("F_h_avg", {"s1": {"VIC": 1.0, "SIC": 2.0}}),
                      runs_table(FINT, {"s1": {"SIC": 1.0}, "s2": {"SIC": 2.0}})])
    results = claims.evaluate(runs, speeds={"s1": 1.0, "s2": 2.0}, claims=(claim, cross))
    assert claims.markdown(results) == "\n".join([
        "| claim | figure | statement | s1 | s2 |",
        "| --- | --- | --- | --- | --- |",
        "| `4.3-fh-vic` | 4.3 | F_h_avg: VIC < SIC | holds (2/2 seeds): VIC 1 vs SIC 2 (-50.0%) | "
        "n/a: n/a |",
        "",
        "| claim | figure | statement | less -> more complex | verdict |",
        "| --- | --- | --- | --- | --- |",
        "| `4.7-fint-harder-SIC` | 4.7 | F_int_avg_241 under SIC: more complex scenario > less "
        "complex | s1 -> s2 | holds (2/2 seeds): SIC 1 -> 2 |"])
    per_only = [r for r in results if "->" not in r["scenario"] and r["scenario"] == "s1"]
    assert claims.markdown(per_only) == "\n".join([
        "| claim | figure | statement | s1 |", "| --- | --- | --- | --- |",
        "| `4.3-fh-vic` | 4.3 | F_h_avg: VIC < SIC | holds (2/2 seeds): VIC 1 vs SIC 2 (-50.0%) |"])
    assert claims.markdown(per_only[:0] + [{**per_only[0], "scenario": "s9"}, *per_only]) \
        .splitlines()[2].endswith("| holds (2/2 seeds): VIC 1 vs SIC 2 (-50.0%) | "
                                  "holds (2/2 seeds): VIC 1 vs SIC 2 (-50.0%) |")
    other = {**per_only[0], "id": "other", "scenario": "s2"}
    assert claims.markdown([per_only[0], other]).splitlines()[3].endswith("| n/a | " + (
        "holds (2/2 seeds): VIC 1 vs SIC 2 (-50.0%) |"))


def test_the_catalogue_table_is_exact():
    picked = (claims.BY_ID["4.6a-human-less-work"], claims.BY_ID["4.7-vic-copes-less"])
    assert claims.catalogue_markdown(picked) == "\n".join([
        "| claim | figure | quote | measurable statement |", "| --- | --- | --- | --- |",
        '| `4.6a-human-less-work` | 4.6a | "the human operator performs less work compared to '
        'the robot under VIC+IFC" | relative_effort: VIC+IFC below 1 |',
        '| `4.7-vic-copes-less` | 4.7 | "VIC itself cannot handle these conflicts by itself '
        'alone as efficiently as the previous scenario" | F_int_avg_241: VIC/SIC (normalised '
        'by SIC) more complex scenario > less complex (cross-scenario) |'])


def test_added_timeseries_columns_are_float_nan_where_no_series():
    runs = pd.DataFrame([{"run_id": 1, "scenario": "s", "controller": "VIC", "seed": 0},
                         {"run_id": 2, "scenario": "s", "controller": "SIC", "seed": 0}])
    out = claims.add_timeseries_metrics(runs, {"1": _series((0.01, 0.0, 0.0), 4)})
    assert out["force_lag"].dtype == float and out["overshoot"].dtype == float
    assert out["force_lag"].iloc[0] == pytest.approx(0.04, abs=1e-12)
    assert np.isnan(out["force_lag"].iloc[1]) and np.isnan(out["overshoot"].iloc[1])
    assert "force_lag" not in runs  # the input is not changed


def _ts(x_des, x, F_h=None, F_r=None, v_des=None):
    n = len(x_des)
    t = np.arange(n) * H
    if v_des is None:
        v_des = np.r_[np.diff(x_des) / H, 0.0]
    F_h = np.zeros(n) if F_h is None else F_h
    F_r = np.zeros(n) if F_r is None else F_r
    return pd.DataFrame({"time": t, "plant.x": x, "plant.x_des": x_des, "plant.v_des": v_des,
                         "plant.F_h": F_h, "plant.F_r_act": F_r})


def test_overshoot_windows_end_at_the_next_move():
    """Two moves up, each overshot by a known amount at its first still sample; the first
    move's window must stop where the second begins (x goes on up there)."""
    x_des = np.r_[np.zeros(5), np.linspace(0, 1, 11)[1:], np.ones(10), np.linspace(1, 2, 11)[1:],
                  2 * np.ones(10)]
    x = x_des.copy()
    x[14] += 0.03  # the first still sample after move 1 (x_des there is its end point)
    x[34] += 0.01
    m = claims.timeseries_metrics(_ts(x_des, x))
    assert m["overshoot"] == pytest.approx(0.02, abs=1e-12)


def test_overshoot_of_a_run_that_starts_moving_or_ends_moving():
    x_des = np.r_[np.linspace(0, 1, 11), np.ones(10), np.linspace(1, 0.5, 11)[1:]]
    x = x_des.copy()
    x[11] += 0.04
    v_des = np.r_[np.diff(x_des) / H, -0.05 / H]  # moving from sample 0; the last move runs on
    m = claims.timeseries_metrics(_ts(x_des, x, v_des=v_des))
    assert m["overshoot"] == pytest.approx(0.04, abs=1e-12)
    x_des = np.r_[0.0, 0.0, np.linspace(0, 1, 11)[1:], np.ones(10), np.linspace(1, 3, 11)[1:],
                  3 * np.ones(10)]
    x = x_des.copy()
    x[11] += 0.05  # moving from sample 1
    x[31] += 0.01
    m = claims.timeseries_metrics(_ts(x_des, x))
    assert m["overshoot"] == pytest.approx(0.03, abs=1e-12)


def test_no_move_is_no_overshoot_and_no_lag():
    m = claims.timeseries_metrics(_ts(np.zeros(50), np.zeros(50)))
    assert np.isnan(m["overshoot"])
    assert m["force_lag"] == 0.0  # constant forces: no shift correlates better


def test_speed_threshold_of_a_move():
    v = np.zeros(40)
    v[10:20] = 1e-9  # at the threshold: not moving
    x_des = np.zeros(40)
    m = claims.timeseries_metrics(_ts(x_des, x_des + 0.1, v_des=v))
    assert np.isnan(m["overshoot"])


@pytest.mark.parametrize("lag_steps", [100, -100])
def test_the_lag_search_reaches_max_lag_and_not_beyond(lag_steps):
    n = 600
    rng = np.random.default_rng(4)
    smooth = np.convolve(rng.normal(size=n + 300), np.ones(9) / 9, mode="same")
    F_h = smooth[150:150 + n]
    F_r = smooth[150 - lag_steps:150 - lag_steps + n]
    m = claims.timeseries_metrics(_ts(np.zeros(n), np.zeros(n), F_h=F_h, F_r=F_r))
    assert m["force_lag"] == pytest.approx(lag_steps * H, abs=1e-12)
    shift = lag_steps + (1 if lag_steps > 0 else -1)  # 1.01 s: beyond the search range
    F_r = smooth[150 - shift:150 - shift + n]
    m = claims.timeseries_metrics(_ts(np.zeros(n), np.zeros(n), F_h=F_h, F_r=F_r))
    assert abs(m["force_lag"]) <= claims.MAX_LAG + 1e-9


def test_a_constant_stretch_of_force_does_not_end_the_lag_search():
    """F_h still after its first 0.5 s: at the longest negative shifts the human's window is
    constant (skipped); the search goes on and finds the true lag."""
    n = 300
    rng = np.random.default_rng(8)
    F_h = np.r_[np.convolve(rng.normal(size=60), np.ones(5) / 5, mode="same"), np.zeros(n - 60)]
    F_r = np.r_[np.zeros(7), F_h[:-7]]
    m = claims.timeseries_metrics(_ts(np.zeros(n), np.zeros(n), F_h=F_h, F_r=F_r))
    assert m["force_lag"] == pytest.approx(0.07, abs=1e-12)


def test_an_overshoot_at_the_last_still_sample_before_the_next_move_counts():
    x_des = np.r_[np.zeros(5), np.linspace(0, 1, 11)[1:], np.ones(10), np.linspace(1, 2, 11)[1:],
                  2 * np.ones(10)]
    x = x_des.copy()
    x[23] += 0.03  # the last still sample of the first move's window (the next starts at 24)
    m = claims.timeseries_metrics(_ts(x_des, x))
    assert m["overshoot"] == pytest.approx(0.015, abs=1e-12)  # (0.03 + 0) / 2


def test_cross_claims_do_not_end_the_evaluation():
    cross, per = claims.BY_ID["4.7-fint-harder-SIC"], claims.BY_ID["4.3-fh-vic"]
    runs = pd.concat([runs_table(FINT, {"s1": {"SIC": 1.0}, "s2": {"SIC": 2.0}}),
                      runs_table("F_h_avg", {"s1": {"VIC": 1.0, "SIC": 2.0}})])
    results = claims.evaluate(runs, speeds={"s1": 1.0, "s2": 2.0}, claims=(cross, per))
    assert [(r["id"], r["scenario"]) for r in results] == [
        ("4.7-fint-harder-SIC", "s1 -> s2"), ("4.3-fh-vic", "s1"), ("4.3-fh-vic", "s2")]
    assert list(claims.to_frame(results)["id"]) == [r["id"] for r in results]


def test_peak_speed_is_the_minimum_jerk_peak():
    # 1 m in 2 s: the minimum-jerk peak speed 1.875 x 1 m / 2 s, at the midpoint
    assert claims.peak_speed("[[0, 0], [2, 1]]") == pytest.approx(0.9375, rel=1e-12)
    assert claims.peak_speed("[[0, 0], [2, 1]]", n=3) == pytest.approx(0.9375, rel=1e-12)
    assert claims.peak_speed("[[0, 0], [2, 1]]", n=2) == pytest.approx(0.0, abs=1e-12)
    assert claims.peak_speed("[[0, 0], [1, -2], [3, -2]]") == pytest.approx(3.75, rel=1e-5)


# -- the agreement share, the jerk cost, the second internal-force reading ----------------------

def _agreement_series(n_agree, n_moving=10, n=21, first=5):
    """Moving (v_des != 0) at samples first .. first + n_moving - 1; F_h = 1 throughout and
    F_r = +1 on the first n_agree moving samples, -1 on the rest, +1 while still."""
    v_des = np.zeros(n)
    v_des[first:first + n_moving] = 0.1
    F_r = np.ones(n)
    F_r[first + n_agree:first + n_moving] = -1.0
    return _ts(np.zeros(n), np.zeros(n), F_h=np.ones(n), F_r=F_r, v_des=v_des)


def test_agreement_is_the_share_of_the_moving_time_with_forces_of_one_sign():
    assert claims.timeseries_metrics(_agreement_series(6))["agreement"] == pytest.approx(0.6)
    assert claims.timeseries_metrics(_agreement_series(0))["agreement"] == 0.0
    df = _agreement_series(10)
    df.loc[7, "plant.F_r_act"] = 0.0  # a zero force is no agreement (F_h F_r > 0)
    assert claims.timeseries_metrics(df)["agreement"] == pytest.approx(0.9)
    df = _agreement_series(10, first=0)  # sample 0 ends no step: the share is over 9
    df.loc[0, "plant.F_r_act"] = -1.0
    assert claims.timeseries_metrics(df)["agreement"] == pytest.approx(1.0)
    assert np.isnan(claims.timeseries_metrics(_ts(np.zeros(30), np.zeros(30)))["agreement"])


@pytest.mark.parametrize(("n_agree", "expected"), [(6, True), (5, False), (4, False)])
def test_the_agreement_claim_on_added_columns(n_agree, expected):
    """'most of the time': more than half; exactly half does not hold."""
    runs = pd.DataFrame([{"run_id": "r", "scenario": "s", "controller": "VIC", "seed": 0,
                          "status": "ok", "E_h": 1.0, "E_r": 1.0}])
    with_ts = claims.add_timeseries_metrics(runs, {"r": _agreement_series(n_agree)})
    (r,) = claims.evaluate(with_ts, claims=(claims.BY_ID["4-agreement-vic"],))
    assert (r["mean"], r["held"], r["total"]) == (expected, int(expected), 1)
    assert r["detail"] == f"VIC {n_agree / 10:.4g}"


def test_jerk_cost_is_the_integrated_squared_jerk_of_the_reference():
    assert claims.jerk_cost(LESS_COMPLEX) == pytest.approx(720.0 * 1.0 / 2.0 ** 5, rel=1e-12)
    assert claims.jerk_cost("[[0, 0], [1, 1], [2, 0]]") == pytest.approx(1440.0, rel=1e-12)
    assert claims.jerk_cost("[[0, 0], [1, 0], [2, 1]]") == pytest.approx(720.0, rel=1e-12)
    from plant_fmu.core.scenario import load_scenario

    for src in (MORE_COMPLEX, "[[0, 0], [1, 1], [3, -0.5], [3.5, -0.5], [4, 0]]"):
        sc = load_scenario(src)  # the jerk by differencing the reference's acceleration
        t = np.linspace(0.0, sc.duration, 40001)
        a = np.array([sc.reference(ti)[2] for ti in t])
        jerk = np.diff(a) / np.diff(t)
        assert claims.jerk_cost(src) == pytest.approx(float(np.sum(jerk ** 2 * np.diff(t))),
                                                      rel=1e-5)


def test_the_shipped_scenarios_rank_as_documented():
    """docs/claims.md: scenario1 3.25, scenario2 150; scenario2 the more complex."""
    assert claims.jerk_cost("scenario1") == pytest.approx(3.25, abs=0.005)
    assert claims.jerk_cost("scenario2") == pytest.approx(150.0, abs=0.5)
    assert claims.order_by_speed(["scenario2", "scenario1"], complexity(
        scenario1="scenario1", scenario2="scenario2")) == [("scenario1", "scenario2")]


def test_the_report_orders_scenarios_by_jerk_cost():
    """Without given measures the report computes jerk_cost of each scenario it can load."""
    from orchestrator.study import report

    cross = claims.BY_ID["4.7-fint-harder-SIC"]
    runs = runs_table(FINT, {LESS_COMPLEX: {"SIC": 1.0}, MORE_COMPLEX: {"SIC": 2.0}})
    by = [r for r in report.evaluate_claims(runs) if r["id"] == cross.id]
    assert [(r["scenario"], r["mean"]) for r in by] == [
        (f"{LESS_COMPLEX} -> {MORE_COMPLEX}", True)]


def test_the_240_catalogue_is_the_same_claims_on_the_second_column():
    old = claims.catalogue(claims.F_INT_240)
    assert (claims.F_INT, claims.F_INT_240) == (FINT, "F_int_avg")
    assert [c.id for c in old] == [c.id for c in claims.CLAIMS]
    on_fint = 0
    for new, was in zip(claims.CLAIMS, old, strict=True):
        assert (was.figure, was.quote, was.cross) == (new.figure, new.quote, new.cross)
        if new.metrics == (FINT,):
            on_fint += 1
            assert was.metrics == ("F_int_avg",)
            assert was.statement == "F_int_avg" + new.statement[len(FINT):]
        else:
            assert (was.metrics, was.statement) == (new.metrics, new.statement)
    assert on_fint == sum(r[1][1] == FINT for r in READINGS.values())


def test_a_table_with_only_the_240_column_decides_only_the_240_reading():
    """A table without F_int_avg_241 leaves the (2.41) claims n/a (not false); the (2.40)
    catalogue decides the same claim on the F_int_avg column."""
    runs = runs_table("F_int_avg", {"s1": {"SIC": 1.0}, "s2": {"SIC": 2.0}})
    (r,) = claims.evaluate(runs, speeds={"s1": 1.0, "s2": 2.0},
                           claims=(claims.BY_ID["4.7-fint-harder-SIC"],))
    assert (r["mean"], r["total"], r["detail"]) == (None, 0, "n/a")
    old = {c.id: c for c in claims.catalogue(claims.F_INT_240)}["4.7-fint-harder-SIC"]
    (r,) = claims.evaluate(runs, speeds={"s1": 1.0, "s2": 2.0}, claims=(old,))
    assert (r["mean"], r["held"], r["total"], r["detail"]) == (True, 2, 2, "SIC 1 -> 2")
