"""The planar study's figures and metric table for docs/planar.md.

    python -m doctools.planar_figures --out docs/figures/planar [--seeds 10]
    python -m doctools.planar_figures --sensitivity

Runs ``orchestrator.study.planar.figures.make_figures`` (every strategy on every planar
scenario for ``--seeds`` noise seeds, in process), prints the mean metric table and the
paths of the figures it wrote; ``--sensitivity`` prints the blend strategy's parameter
table instead (``blend_sensitivity``, seeds 0 and 1).
"""

import argparse
import sys

from orchestrator.study.planar.figures import blend_sensitivity, make_figures


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m doctools.planar_figures",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--out", help="directory for the figures and tables")
    parser.add_argument("--seeds", type=int, default=10, help="noise seeds per run (default 10)")
    parser.add_argument("--sensitivity", action="store_true",
                        help="print the blend's parameter table instead (seeds 0 and 1)")
    args = parser.parse_args(argv)
    if args.seeds < 1:
        parser.error("--seeds must be >= 1")
    if args.sensitivity:
        print(blend_sensitivity())
        return 0
    if args.out is None:
        parser.error("--out DIR is required (except with --sensitivity)")
    _, summary, paths = make_figures(args.out, args.seeds)
    table = summary.xs("mean", axis=1, level=1)[["ISE", "ISE_theta", "F_h_avg", "E_h",
                                                 "efficiency", "path_dev", "final_pos_err",
                                                 "final_theta_err", "success"]]
    print(table.to_string(float_format=lambda v: f"{v:.3g}"))
    for path in paths:
        print(path, file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
