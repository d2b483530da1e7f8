"""Random planar tasks: seeded waypoints in a documented envelope (``docs/planar.md``).

``random_scenario(seed)`` draws a task no one hand-picked, from the plant's own
generator (``SplitMix64``, so a task is the same on every machine and in the FMU):

- 2 or 3 moves (equally likely), the first starting at rest at t = 0.5 s from the
  pose (0, 0, 0);
- each move lasts T ~ U[3, 5] s (minimum jerk per coordinate, as every scenario),
  displaces the centre by d_e ~ U[-1.5, 1.5] m along the table and d_n ~ U[-1, 1] m
  across it (in the table's frame at the start of the move), and turns it by
  dtheta ~ U[-pi/2, pi/2] rad;
- a rest of U[0, 1] s follows each move (a repeated pose; none after the last);
- the task ends 2.5 s after the last waypoint (time to settle).

So a move is any mix of a carry, a sideways step and a turn of up to a quarter, at a
peak speed of at most 1.1 m/s. The source string ``random:SEED`` (``load_planar_scenario``)
names the task ``random-SEED``.
"""

import math

from ..rng import SplitMix64

PREFIX = "random:"
MOVES = (2, 3)
MOVE_TIME = (3.0, 5.0)  # s
ALONG = 1.5  # m, |d_e| at most
ACROSS = 1.0  # m, |d_n| at most
TURN = 0.5 * math.pi  # rad, |dtheta| at most
REST = (0.0, 1.0)  # s
START = 0.5  # s
SETTLE = 2.5  # s
MAX_SEED = (1 << 63) - 1


def _between(rng, lo, hi):
    return lo + (hi - lo) * rng.uniform()


def random_waypoints(seed):
    """The waypoints ``((t, x, y, theta), ...)`` and the duration of task ``seed``."""
    rng = SplitMix64(seed)
    moves = MOVES[0] if rng.uniform() <= 0.5 else MOVES[1]
    t, x, y, th = START, 0.0, 0.0, 0.0
    points = [(t, x, y, th)]
    for k in range(moves):
        T = _between(rng, *MOVE_TIME)
        d_e = _between(rng, -ALONG, ALONG)
        d_n = _between(rng, -ACROSS, ACROSS)
        turn = _between(rng, -TURN, TURN)
        c, s = math.cos(th), math.sin(th)
        t, x, y, th = t + T, x + d_e * c - d_n * s, y + d_e * s + d_n * c, th + turn
        points.append((t, x, y, th))
        if k < moves - 1:
            rest = _between(rng, *REST)
            if rest >= 0.05:  # a rest shorter than the scenario's MIN_SEGMENT is none
                t += rest
                points.append((t, x, y, th))
    return tuple(points), math.ceil((t + SETTLE) * 100.0) / 100.0  # on the 10 ms grid


def random_scenario_data(seed):
    """The scenario table of task ``seed`` (for ``PlanarScenario.from_dict``)."""
    points, duration = random_waypoints(seed)
    return {"name": f"random-{seed}", "duration": duration,
            "description": f"random task {seed} (plant_fmu.core.planar.generate)",
            "waypoints": [list(p) for p in points]}
