"""``phri-cosim report BATCH_DIR --out REPORT_DIR [--format png|pdf|svg] [--dpi N]``:
``orchestrator.study.report.write_report``, with a progress line per figure."""

from ..engine import outdir
from .flags import add_force_flag

DESCRIPTION = """\
Write the figures (the thesis's 3.x and 4.x for a 1D batch; top views, profiles, metric
bars and animations for a planar one), summary.csv and index.md (the metrics table and
the thesis's claims checked against the batch) from a batch output directory.
Progress goes to stderr (a bar on a terminal, lines elsewhere)."""


def add_parser(subparsers):
    from ..study.figure_output import FORMATS

    p = subparsers.add_parser("report", help="figures and an index page from a batch directory",
                              description=DESCRIPTION)
    p.add_argument("dir", metavar="BATCH_DIR", help="a batch output directory")
    p.add_argument("--out", required=True, metavar="REPORT_DIR", help="where the report goes")
    p.add_argument("--format", choices=FORMATS, default="png",
                   help="figure file format (default png; pdf and svg are vector graphics "
                        "for a paper; the planar animations stay GIF)")
    p.add_argument("--dpi", type=float, default=None, metavar="N",
                   help="raster resolution in dots per inch (default 120 for the 1D figures, "
                        "110 for the planar ones)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    add_force_flag(p)
    p.set_defaults(handler=main)
    return p


def main(args):
    from ..engine.progress import Progress
    from ..study.figure_output import FigureOutput
    from ..study.report import write_report

    progress = Progress(None, "report", unit="file", interval=2.0,
                        mode="off" if args.quiet else "auto")
    try:
        with outdir.claim(args.out, "report", force=args.force):
            path = write_report(args.dir, args.out,
                                FigureOutput(args.format, args.dpi, progress))
    finally:
        progress.close()
    print(path)
    return 0
