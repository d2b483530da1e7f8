"""A population of virtual humans: one drawn per seed, so that a seed means a person.

With ``human_population = true`` in a batch spec, each run's virtual human (the PD of
Chapter 3) gets its gains, reaction delay and force limit drawn from ``RANGES`` by the
run's seed, on top of the seed's sensor noise. The nominal human (the plant's defaults,
docs/parameters.md) lies inside every range. "Holds on every seed" then means "holds for
every human of the sample", not only for every noise draw.

The draw is uniform in each range, from ``numpy.random.default_rng([SALT, seed])``: the
same seed gives the same human on every machine, and the plant's own noise stream
(seeded by the same ``plant.seed``) is untouched. The damping is drawn as a damping
ratio zeta of the human's PD on the table, Kd_h = 2 zeta sqrt(Kp_h M), M the plant's
default mass; the report and the run record know the drawn values only through the
seed (they are recomputed here), and they are part of each run's run_id.
"""

import math

import numpy as np

from plant_fmu.core import PlantParams

SALT = 0x6875_6D61_6E  # "human": keeps the population's stream apart from other seeded draws

# (low, high, unit, reason); the nominal human in brackets
RANGES = {
    "plant.Kp_h": (100.0, 500.0, "N/m", "human arm stiffness in cooperative carrying, "
                   "100-500 N/m (Ikeura et al.) [200]"),
    "zeta_h": (0.35, 0.8, "1", "damping ratio of the human's PD on the 44 kg table, from a "
               "springy to a well-damped arm [0.53]"),
    "plant.human_delay": (0.05, 0.2, "s", "reaction delay, from reflex (about 50 ms) to "
                          "voluntary (about 150-200 ms) responses [0.1]"),
    "plant.F_h_max": (150.0, 400.0, "N", "strongest push, from a one-handed to a firm "
                      "two-handed one [400]"),
}
DRAWN = ("plant.Kp_h", "plant.Kd_h", "plant.human_delay", "plant.F_h_max")


def draw_human(seed):
    """{plant parameter: value} of the virtual human of ``seed`` (values rounded to 4 digits)."""
    rng = np.random.default_rng([SALT, int(seed)])
    u = {name: float(rng.uniform(lo, hi)) for name, (lo, hi, _, _) in RANGES.items()}
    mass = PlantParams().M
    kp = u["plant.Kp_h"]
    out = {"plant.Kp_h": kp, "plant.Kd_h": 2.0 * u["zeta_h"] * math.sqrt(kp * mass),
           "plant.human_delay": u["plant.human_delay"], "plant.F_h_max": u["plant.F_h_max"]}
    return {k: float(f"{v:.4g}") for k, v in out.items()}


def with_human(params, seed):
    """``params`` with the human of ``seed`` added (a drawn address must not be in params)."""
    return {**dict(params), **draw_human(seed)}


def ranges_markdown():
    """The ranges as a markdown table (docs/claims.md)."""
    lines = ["| drawn | range | unit | why |", "| --- | --- | --- | --- |"]
    lines += [f"| `{name}` | {lo:g} to {hi:g} | {unit} | {why} |"
              for name, (lo, hi, unit, why) in RANGES.items()]
    return "\n".join(lines)
