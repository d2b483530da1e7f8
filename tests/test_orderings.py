"""Chapter 4's findings, reproduced with the shipped robot_drives profile (docs/claims.md).

The profile is the default batch with an active nominal damping, b0 = +20 N.s/m
(orchestrator/study/data/robot_drives_batch.toml): the robot drives the table, and the
orderings of Chapter 4 appear; at the defaults the human leads and most of them fail
(docs/who-leads.md). Means over 10 noise seeds, both scenarios, in-process runs (the FMU
loop is shown equal to these elsewhere). Each assertion would fail if its ordering
broke; the thesis's remaining claims are reported, not asserted, by
``phri-cosim report`` (index.md, "Chapter 4 orderings").
"""

import pytest

from orchestrator.study.batch.spec import shipped_fixed
from orchestrator.study.controllers import CONTROLLERS
from orchestrator.study.inprocess import run_in_process
from orchestrator.study.metrics import metrics_from_timeseries

SEEDS = range(10)
SCENARIOS = ("scenario1", "scenario2")


@pytest.fixture(scope="module")
def means():
    """{scenario: {controller: {metric: mean over seeds}}}."""
    robot_drives = shipped_fixed("robot_drives")
    table = {}
    for scenario in SCENARIOS:
        table[scenario] = {}
        for controller in CONTROLLERS:
            rows = [metrics_from_timeseries(
                run_in_process(scenario, controller, seed, robot_drives)) for seed in SEEDS]
            table[scenario][controller] = {k: sum(r[k] for r in rows) / len(rows)
                                           for k in rows[0]}
    return table


def _column(m, metric):
    return {c: m[c][metric] for c in m}


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("metric", ["ISE", "ITSE"])
def test_vic_tracks_better_than_sic(means, scenario, metric):
    m = _column(means[scenario], metric)
    assert m["VIC"] < m["SIC"], m


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("metric", ["F_h_avg", "F_r_avg"])
def test_average_forces_lower_under_vic_and_sic_ifc(means, scenario, metric):
    m = _column(means[scenario], metric)
    assert m["VIC"] < m["SIC"], m
    assert m["SIC+IFC"] < m["SIC"], m


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_internal_force_ordering(means, scenario):
    m = _column(means[scenario], "F_int_avg")
    assert max(m, key=m.get) == "SIC", m
    assert min(m, key=m.get) == "VIC+IFC", m
    assert m["SIC+IFC"] < m["SIC"], m
    assert m["VIC+IFC"] < m["VIC"], m


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("metric", ["E_r", "E_h"])
def test_energy_ordering(means, scenario, metric):
    m = _column(means[scenario], metric)
    assert max(m, key=m.get) == "SIC", m
    assert m["VIC"] < m["SIC+IFC"], m


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_efficiency_highest_under_vic_ifc(means, scenario):
    m = _column(means[scenario], "efficiency")
    assert max(m, key=m.get) == "VIC+IFC", m


@pytest.mark.parametrize("controller", list(CONTROLLERS))
def test_internal_force_higher_in_scenario2(means, controller):
    f1 = means["scenario1"][controller]["F_int_avg"]
    f2 = means["scenario2"][controller]["F_int_avg"]
    assert f2 > f1, (f1, f2)


@pytest.mark.parametrize("base", ["SIC", pytest.param("VIC", marks=pytest.mark.xfail(
    strict=True, reason="does not hold since the actuator delay is exact (25 ms, not 30 ms): "
    "IFC lowers VIC's internal force by 52.0 % in scenario1 and 50.4 % in scenario2; "
    "docs/claims.md, claim 4.7-ifc-more-significant"))])
def test_ifc_relative_reduction_larger_in_scenario2(means, base):
    def reduction(scenario):
        m = _column(means[scenario], "F_int_avg")
        return 1.0 - m[base + "+IFC"] / m[base]
    assert reduction("scenario2") > reduction("scenario1"), (
        reduction("scenario1"), reduction("scenario2"))


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("seed", [0, 3, 7])
@pytest.mark.parametrize("base", ["SIC", "VIC"])
def test_ifc_lowers_internal_force(scenario, seed, base):
    """Same scenario and seed: switching IFC on lowers the mean |F_int| (sign of 2.42)."""
    without = metrics_from_timeseries(run_in_process(scenario, base, seed))["F_int_avg"]
    with_ifc = metrics_from_timeseries(run_in_process(scenario, base + "+IFC", seed))["F_int_avg"]
    assert with_ifc < without, (without, with_ifc)
