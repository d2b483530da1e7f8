"""``phri-cosim build [--out DIR]``: the FMUs into ``fmus/`` (``orchestrator.fmukit.build``)."""

import sys


def add_parser(subparsers):
    p = subparsers.add_parser("build", help="build the FMUs into fmus/")
    p.add_argument("--out", default="fmus", metavar="DIR", help="output directory (default fmus)")
    p.set_defaults(handler=main)
    return p


def main(args):
    from ..fmukit.build import build_fmus_with_notes

    paths, notes = build_fmus_with_notes(args.out)
    for role, path in paths.items():
        print(f"{role}: {path}")
    for note in notes:
        print(f"note: {note}", file=sys.stderr)
    return 0
