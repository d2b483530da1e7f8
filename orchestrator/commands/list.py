"""``phri-cosim list scenarios|controllers|parameters``: ``orchestrator.study.listing``."""


def add_parser(subparsers):
    p = subparsers.add_parser(
        "list", help="list the shipped scenarios, controllers or parameters",
        description="List what the study ships: scenarios (1D and planar: name, duration, "
                    "waypoints, description), controllers (the 1D controllers SIC, VIC, "
                    "SIC+IFC, VIC+IFC and the planar strategies, both given as --controller) "
                    "or parameters (every COMPONENT.VARIABLE with its default, unit and "
                    "range; docs/parameters.md explains them).")
    p.add_argument("topic", choices=["scenarios", "controllers", "parameters"],
                   help="what to list")
    p.set_defaults(handler=main)
    return p


def main(args):
    from ..study.listing import rows

    table = rows(args.topic)
    widths = [max(len(r[i]) for r in table) for i in range(len(table[0]))]
    for r in table:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip())
    return 0
