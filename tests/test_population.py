"""A population of virtual humans (orchestrator/study/population.py): the draw, the batch
spec's ``human_population`` and the report's recomputation of a drawn human's run."""

import math

import numpy as np
import pandas as pd
import pytest

from orchestrator.study.batch import BatchSpec, BatchSpecError, load_spec, resolve_spec_path
from orchestrator.study.inprocess import run_in_process
from orchestrator.study.population import DRAWN, RANGES, SALT, draw_human, with_human
from orchestrator.study.report import regenerate_timeseries
from plant_fmu.core import PlantParams

BASE = {"scenarios": ["scenario1"], "controllers": ["SIC", "VIC"], "seeds": 4}


def test_draw_is_reproducible_inside_the_ranges_and_differs_by_seed():
    humans = [draw_human(k) for k in range(50)]
    assert humans[7] == draw_human(7)
    assert len({tuple(h.values()) for h in humans}) == 50
    M = PlantParams().M
    for h in humans:
        assert set(h) == set(DRAWN)
        for name in ("plant.Kp_h", "plant.human_delay", "plant.F_h_max"):
            lo, hi = RANGES[name][:2]
            assert lo * (1 - 1e-3) <= h[name] <= hi * (1 + 1e-3), (name, h)
        zeta = h["plant.Kd_h"] / (2.0 * math.sqrt(h["plant.Kp_h"] * M))
        assert 0.35 * (1 - 2e-3) <= zeta <= 0.8 * (1 + 2e-3), h
        PlantParams.from_mapping({k.split(".")[1]: v for k, v in h.items()})  # valid plant


def test_draw_is_the_documented_uniform_stream():
    """Independently of draw_human: numpy's generator seeded [SALT, seed], four uniforms in
    the order of RANGES, Kd from the damping ratio, rounded to 4 significant digits."""
    seed = 3
    rng = np.random.default_rng([SALT, seed])
    u = [rng.uniform(lo, hi) for lo, hi, _, _ in RANGES.values()]
    kd = 2.0 * u[1] * math.sqrt(u[0] * 44.0)
    expected = [float(f"{v:.4g}") for v in (u[0], kd, u[2], u[3])]
    assert list(draw_human(seed).values()) == expected


def test_nominal_human_lies_inside_every_range():
    p = PlantParams()
    zeta = p.Kd_h / (2.0 * math.sqrt(p.Kp_h * p.M))
    nominal = {"plant.Kp_h": p.Kp_h, "zeta_h": zeta, "plant.human_delay": p.human_delay,
               "plant.F_h_max": p.F_h_max}
    for name, (lo, hi, _, _) in RANGES.items():
        assert lo <= nominal[name] <= hi, name


def test_spec_draws_one_human_per_seed_into_each_run():
    nominal = BatchSpec.from_dict(BASE).runs()
    drawn = BatchSpec.from_dict({**BASE, "human_population": True,
                                 "fixed": {"controller.b0": 15.0}}).runs()
    assert len(drawn) == len(nominal) == 8
    for cfg in drawn:
        assert cfg.params == {"controller.b0": 15.0, **draw_human(cfg.seed)}
    # the same seed has the same human under every controller; the run_ids differ from the
    # nominal batch's and from each other
    by_seed = {}
    for cfg in drawn:
        by_seed.setdefault(cfg.seed, []).append(cfg.params)
    assert all(a == b for a, b in by_seed.values())
    assert not {c.run_id for c in drawn} & {c.run_id for c in nominal}
    assert len({c.run_id for c in drawn}) == 8
    assert BatchSpec.from_dict({**BASE, "human_population": True}).to_dict()["human_population"]
    assert "human_population" not in BatchSpec.from_dict(BASE).to_dict()


@pytest.mark.parametrize("changes, match", [
    ({"human_population": "yes"}, r"'human_population' must be true or false, got 'yes'"),
    ({"human_population": True, "fixed": {"plant.Kp_h": 300.0}},
     r"human_population = true draws plant.Kp_h per seed; remove it from \[grid\]"),
    ({"human_population": True, "grid": {"plant.human_delay": [0.1, 0.2]}},
     r"draws plant.human_delay per seed"),
])
def test_spec_errors(changes, match):
    with pytest.raises(BatchSpecError, match=match):
        BatchSpec.from_dict({**BASE, **changes})


def test_planar_spec_refuses_the_population():
    with pytest.raises(BatchSpecError, match="human_population.*drawn for the 1D table study"):
        BatchSpec.from_dict({"study": "planar", "scenarios": ["planar_straight"],
                             "strategies": ["per-axis"], "seeds": 1, "human_population": True})


def test_shipped_population_spec():
    s = load_spec(resolve_spec_path("population"))
    assert s.human_population and s.n_runs == 80
    assert s.controllers == ("SIC", "VIC", "SIC+IFC", "VIC+IFC")


def test_report_recomputes_the_drawn_human():
    row = pd.Series({"scenario": "scenario1", "controller": "VIC", "seed": 6, "run_id": "x"})
    df = regenerate_timeseries(row, population=True)
    expected = run_in_process("scenario1", "VIC", 6, with_human({}, 6))
    assert np.array_equal(df.to_numpy(), expected.to_numpy())
    nominal = regenerate_timeseries(row)
    assert not np.array_equal(df["plant.F_h"].to_numpy(), nominal["plant.F_h"].to_numpy())
