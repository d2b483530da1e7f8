"""``phri-cosim info FMU|SSP... [--format text|json]``: ``orchestrator.engine.info``."""


def add_parser(subparsers):
    p = subparsers.add_parser(
        "info", help="describe an FMU or an SSP system",
        description="Describe an FMU (FMI version, interfaces, capabilities, variables with "
                    "causality, unit and start value) or an SSP system (components, "
                    "connections, parameter bindings), without running it.")
    p.add_argument("paths", nargs="+", metavar="FMU|SSP", help=".fmu, .ssp or .ssd files")
    p.add_argument("--format", choices=["text", "json"], default="text",
                   help="output format (default text)")
    p.set_defaults(handler=main)
    return p


def main(args):
    import json

    from ..engine.info import describe, format_info

    for i, path in enumerate(args.paths):
        info = describe(path)
        if args.format == "json":
            print(json.dumps(info, indent=2, default=str))
        else:
            print(("\n" if i else "") + format_info(info))
    return 0
