"""``phri-cosim report DIR --out DIR``: ``orchestrator.study.report.write_report``."""


from ..engine import outdir
from .flags import add_force_flag


def add_parser(subparsers):
    p = subparsers.add_parser("report", help="figures and an index page from a batch directory")
    p.add_argument("dir", metavar="DIR", help="a batch output directory")
    p.add_argument("--out", required=True, metavar="DIR", help="where the report goes")
    add_force_flag(p)
    p.set_defaults(handler=main)
    return p


def main(args):
    from ..study.report import write_report

    with outdir.claim(args.out, "report", force=args.force):
        path = write_report(args.dir, args.out)
    print(path)
    return 0
