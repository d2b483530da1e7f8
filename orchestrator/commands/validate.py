"""``phri-cosim validate FMU|SYSTEM... [--format table|json|junit]``: the checks of
``orchestrator.engine.validate``; exit 1 when a check fails."""


def add_parser(subparsers):
    p = subparsers.add_parser("validate", help="check FMI 2.0 and 3.0 FMUs and SSP systems "
                                               "(.ssp, .ssd); exit 1 when a check fails")
    p.add_argument("fmus", nargs="*", metavar="FMU|SYSTEM",
                   help="the FMU files or SSP systems to check")
    p.add_argument("--format", choices=["table", "json", "junit"], default="table",
                   help="output format (default table; junit for CI)")
    p.add_argument("--check", action="append", metavar="NAME",
                   help="run only this check (repeatable): fmpy-validate, fmutool-check, "
                        "runtime-smoke, fmi2-rules, fmi3-rules")
    p.add_argument("--rules", nargs="?", const="fmi2", choices=["fmi2", "fmi3"],
                   help="list the static FMI 2.0 rules of the fmi2-rules check (or, with "
                        "fmi3, the FMI 3.0 rules of fmi3-rules) and exit")
    p.set_defaults(handler=main)
    return p


def main(args):
    if getattr(args, "rules", False):
        from ..engine.validate import fmi2_rules, fmi3_rules
        print((fmi3_rules if args.rules == "fmi3" else fmi2_rules).rules_table())
        return 0
    from ..engine.errors import ConfigError
    from ..engine.validate import CHECKS, FORMATS, is_system, validate_fmu, validate_system

    only = getattr(args, "check", None) or None
    names = [name for name, _ in CHECKS]
    if not args.fmus:
        raise ConfigError("validate: give one or more FMU files or SSP systems (or --rules to "
                          "list the rules)")
    unknown = sorted(set(only or ()) - set(names))
    if unknown:
        raise ConfigError(f"validate --check {', '.join(unknown)}: no such check "
                          f"(the checks are {', '.join(names)})")
    results = []
    for path in args.fmus:
        results.extend(validate_system(path) if is_system(path) else validate_fmu(path, only))
    print(FORMATS[args.format](results))
    return 0 if all(r.passed for r in results) else 1
