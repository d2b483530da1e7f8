"""``phri-cosim validate FMU|SYSTEM... [--format table|json|junit]``: the checks of
``orchestrator.engine.validate``; exit 1 when a check fails."""


def add_parser(subparsers):
    p = subparsers.add_parser(
        "validate", help="check FMI 2.0 and 3.0 FMUs and SSP systems (.ssp, .ssd); exit 1 "
                         "when a check fails",
        description="Check FMI 2.0 and 3.0 FMUs (anyone's) with four independent checks: "
                    "fmpy-validate, fmutool-check, runtime-smoke (in a child process) and "
                    "the static fmi2-rules or fmi3-rules; SSP systems with the system check "
                    "(docs/ci.md). Exit 1 when a check fails, 2 for a path that does not "
                    "exist. Progress goes to stderr when several files are checked.")
    p.add_argument("fmus", nargs="*", metavar="FMU|SYSTEM",
                   help="the FMU files or SSP systems to check")
    p.add_argument("--format", choices=["table", "json", "junit"], default="table",
                   help="output format (default table; junit for CI)")
    p.add_argument("--check", action="append", metavar="NAME",
                   help="run only this check (repeatable): fmpy-validate, fmutool-check, "
                        "runtime-smoke, fmi2-rules, fmi3-rules")
    p.add_argument("--quiet", action="store_true",
                   help="no progress on stderr (shown when checking several files)")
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
    import os

    missing = [path for path in args.fmus if not os.path.exists(path)]
    if missing:  # a usage error (exit 2, as every verb), not a failed check (exit 1)
        raise ConfigError(f"validate: no such file: {', '.join(missing)}; give the paths of "
                          "FMU files or SSP systems (.ssp, .ssd)")
    from ..engine.progress import Progress

    progress = Progress(len(args.fmus), "validate", unit="file", interval=2.0,
                        mode="off" if getattr(args, "quiet", False) or len(args.fmus) < 2
                        else "auto")
    results = []
    try:
        for path in args.fmus:
            found = validate_system(path) if is_system(path) else validate_fmu(path, only)
            results.extend(found)
            progress.update(ok=all(r.passed for r in found), what=path)
    finally:
        progress.close()
    print(FORMATS[args.format](results))
    return 0 if all(r.passed for r in results) else 1
