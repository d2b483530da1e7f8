"""The selection table of a planar parameter search (docs/planar.md, "partner").

A selection batch (examples/planar_*_select.toml) runs one strategy over held-out tasks on
a grid of parameters. This groups its metrics.csv by the grid's columns and prints, per
setting, the successes, divergences, path deviations and the mean human effort, in the
order of the rule fixed before the search: the most successes, then the least mean F_h_avg
(the first row is the choice).

    python -m doctools.planar_select results/pair_select
"""

import argparse
import sys
from pathlib import Path

import pandas as pd


def selection_table(metrics):
    """Rows per grid setting, best first by the rule (most successes, least mean F_h_avg)."""
    grid = [c for c in metrics.columns if c.startswith(("controller.", "plant."))]
    if not grid:
        raise ValueError("the metrics have no grid columns (controller.* or plant.*): "
                         "give the output directory of a selection batch")
    rows = []
    for key, g in metrics.groupby(grid, sort=True):
        key = key if isinstance(key, tuple) else (key,)
        rows.append({**dict(zip(grid, key, strict=True)),
                     "success": int(g["success"].fillna(0).sum()), "runs": len(g),
                     "diverged": int(g["diverged"].sum()),
                     "path_dev_median": g["path_dev"].median(),
                     "path_dev_max": g["path_dev"].max(),
                     "F_h_avg_mean": g["F_h_avg"].mean()})
    table = pd.DataFrame(rows)
    return table.sort_values(["success", "F_h_avg_mean"], ascending=[False, True],
                             kind="stable").reset_index(drop=True)


def markdown(table):
    grid = [c for c in table.columns if c.startswith(("controller.", "plant."))]
    head = [c.split(".", 1)[1] for c in grid] + [
        "success", "diverged", "path_dev median (m)", "path_dev max (m)", "F_h_avg mean (N)"]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for i, r in table.iterrows():
        cells = [f"{r[c]:g}" for c in grid]
        if i == 0:
            cells = [f"**{c}**" for c in cells]
        cells += [f"{int(r['success'])}/{int(r['runs'])}", f"{int(r['diverged'])}",
                  f"{r['path_dev_median']:.3f}", f"{r['path_dev_max']:.3f}",
                  f"{r['F_h_avg_mean']:.2f}"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("batch", type=Path, help="the selection batch's output directory")
    args = ap.parse_args(argv)
    metrics = pd.read_csv(args.batch / "metrics.csv")
    print(markdown(selection_table(metrics)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
