"""``phri-cosim build [--out DIR]``: the FMUs into ``fmus/`` (``orchestrator.fmukit.build``)."""

import sys

DESCRIPTION = """\
Build the FMUs into DIR: TableHumanPlant and HapticController (1D), TableHumanPlant2D and
HapticController2D (planar) with pythonfmu, and with a C compiler the native twins
TableHumanPlantNative and HapticControllerNative (win64 DLLs too with mingw-w64).
Reproducible: the same checkout gives the same bytes (set SOURCE_DATE_EPOCH to stamp
another generation date). Progress goes to stderr."""


def add_parser(subparsers):
    p = subparsers.add_parser("build", help="build the FMUs into fmus/", description=DESCRIPTION)
    p.add_argument("--out", default="fmus", metavar="DIR", help="output directory (default fmus)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(handler=main)
    return p


def main(args):
    from ..engine.progress import Progress
    from ..fmukit.build import build_fmus_with_notes, planned_count

    progress = Progress(planned_count(), "build", unit="FMU", interval=2.0,
                        mode="off" if args.quiet else "auto")
    try:
        paths, notes = build_fmus_with_notes(args.out, progress)
    finally:
        progress.close()
    for role, path in paths.items():
        print(f"{role}: {path}")
    for note in notes:
        print(f"note: {note}", file=sys.stderr)
    return 0
