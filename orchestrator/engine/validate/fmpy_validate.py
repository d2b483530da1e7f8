"""The ``fmpy-validate`` check: fmpy's validation of modelDescription.xml (XML schema,
names, start values, causality/variability/initial, units, ModelStructure)."""


def check_fmpy(path):
    from fmpy.validation import validate_fmu

    problems = validate_fmu(path)
    return not problems, [f"{len(problems)} problem(s)"] + list(problems)
