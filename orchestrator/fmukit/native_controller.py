"""HapticControllerNative.fmu: the controller in C, built by ``phri-cosim build``.

The C sources in ``controller_fmu/native`` are the twin of ``controller_fmu/core``:
``haptic_controller.c`` holds the observer with its steady-state gain from the same
Riccati iteration (observer.py, linalg.py), the predictor, Tables 2.1 and 2.2
(fuzzy.py), the impedance law, the IFC and the safety clamps (controller.py) and the
parameter checks (params.py), written in the same operation order so that, compiled
with ``-ffp-contract=off``, it gives the Python controller's outputs bit for bit;
``fmi2_controller.c`` maps it onto the FMI 2.0 layer both native FMUs compile in
(``native_common/``, see ``native.py``: the error model of the pythonfmu shell,
``orchestrator/fmukit/shell.py``), with the communication-step rule of
``controller_fmu/slave.py``.

Nothing numeric is hard-coded in C. At build time this module writes
``phri_controller_generated.h`` from the Python tables: the parameters' names,
defaults (exact hexadecimal doubles), units and rules from
``controller_fmu.core.params.PARAMETERS``; the rule table ``fuzzy.RULES``; the
Riccati tolerance and iteration limit (``steady_state_gain``'s defaults); the
plausibility limits of the inputs (controller.py), ``MIN_TS``/``MAX_TS``,
``MAX_SAMPLES_PER_STEP`` (slave.py) and the shell's time tolerance; and the value
references of the slave.

``modelDescription.xml`` is the pythonfmu slave's own description
(``HapticControllerSlave.to_xml()``) with the model identifier, GUID and
capabilities of this FMU; the GUID is a hash of the sources, the generated header
and the description. The FMU is also a source-code FMU (``sources/`` and
``<SourceFiles>``). With ``x86_64-w64-mingw32-gcc`` on PATH (Debian
``gcc-mingw-w64-x86-64``) it also carries ``binaries/win64/HapticControllerNative.dll``.
"""

import inspect
from pathlib import Path

from .native import NativeBuildError, NativeFMU, build_native_fmu, c_double, c_string

MODEL_IDENTIFIER = "HapticControllerNative"
SOURCE_DIR = Path(__file__).resolve().parents[2] / "controller_fmu" / "native"
SOURCES = ("haptic_controller.c", "fmi2_controller.c")
HEADERS = ("haptic_controller.h",)
GENERATED = "phri_controller_generated.h"
# the parameters the C code implements, in the order of its phrc_params struct
C_PARAMETERS = ("Ts", "M", "R_v", "R_w", "W_x", "W_v", "Kp", "Ki", "b0", "variable_impedance",
                "internal_force_control", "K_RRG_low", "K_RRG_high", "v_scale", "dF_scale",
                "tau_dF", "kp_ifc", "ki_ifc", "ifc_reset", "F_max", "dF_max", "b_min", "b_max")
C_INPUTS = ("v_meas", "F_r_meas")
RULES = {"pos": "p", "nonneg": "n", "real": "r", "bool": "b", "period": "T"}


def _slave_variables():
    """(vr, name, kind, index) per value reference, from the pythonfmu slave's registration.

    kind: P Real parameter, B Boolean parameter, U Real input, O Real output.
    """
    from pythonfmu import Boolean, Real
    from pythonfmu.enums import Fmi2Causality

    from controller_fmu.slave import HapticControllerSlave

    slave = HapticControllerSlave(instance_name="phri-native-build")
    variables = []
    counts = {"P": 0, "U": 0, "O": 0}
    for vr, var in sorted(slave.vars.items()):
        kind = None
        if var.causality == Fmi2Causality.parameter and isinstance(var, (Real, Boolean)):
            kind, group = ("B" if isinstance(var, Boolean) else "P"), "P"
        elif var.causality == Fmi2Causality.input and isinstance(var, Real):
            kind = group = "U"
        elif var.causality == Fmi2Causality.output and isinstance(var, Real):
            kind = group = "O"
        if kind is None:
            raise NativeBuildError(f"the controller slave's variable {var.name!r} has a type "
                                   "or causality the native controller does not implement")
        variables.append((vr, var.name, kind, counts[group]))
        counts[group] += 1
    if [vr for vr, *_ in variables] != list(range(len(variables))):
        raise NativeBuildError("the controller slave's value references are not 0..n-1")
    return slave, variables


def generated_header(guid):
    """Text of phri_controller_generated.h (see the module docstring)."""
    from controller_fmu import slave as slave_module
    from controller_fmu.core import PARAMETERS, ControllerOutput
    from controller_fmu.core import RULES as FUZZY_RULES
    from controller_fmu.core import controller as controller_module
    from controller_fmu.core import params as params_module
    from controller_fmu.core.observer import steady_state_gain

    if tuple(PARAMETERS) != C_PARAMETERS or any(spec[2] not in RULES
                                                 for spec in PARAMETERS.values()):
        new = sorted(set(PARAMETERS) - set(C_PARAMETERS))
        raise NativeBuildError(
            "controller_fmu.core.PARAMETERS no longer matches the native controller's C code "
            f"(expected {list(C_PARAMETERS)}, got {list(PARAMETERS)}"
            f"{'; not implemented in C: ' + ', '.join(new) if new else ''}): implement them "
            "in controller_fmu/native/haptic_controller.c")
    _, variables = _slave_variables()
    outputs = [name for _, name, kind, _ in variables if kind == "O"]
    if outputs != list(ControllerOutput._fields):
        raise NativeBuildError(f"controller outputs {outputs} differ from the C code's "
                               f"{list(ControllerOutput._fields)}")
    inputs = [name for _, name, kind, _ in variables if kind == "U"]
    if tuple(inputs) != C_INPUTS or tuple(n for n, *_ in slave_module.INPUTS) != C_INPUTS:
        raise NativeBuildError(f"controller inputs {inputs}, the C code has {list(C_INPUTS)}")
    gain_defaults = inspect.signature(steady_state_gain).parameters
    tol, max_iter = gain_defaults["tol"].default, gain_defaults["max_iter"].default
    names = list(PARAMETERS)
    lines = [
        "/* Generated by orchestrator/fmukit/native_controller.py from the Python controller's",
        " * tables: do not edit. */",
        "#ifndef PHRI_CONTROLLER_GENERATED_H",
        "#define PHRI_CONTROLLER_GENERATED_H",
        f"#define PHRC_MODEL_IDENTIFIER {c_string(MODEL_IDENTIFIER)}",
        f"#define PHRC_GUID {c_string(guid)}",
        f"#define PHRC_RICCATI_TOL ({c_double(tol)})",
        f"#define PHRC_RICCATI_MAX_ITER {int(max_iter)}L",
        f"#define PHRC_MIN_TS ({c_double(params_module.MIN_TS)})",
        f"#define PHRC_MAX_TS ({c_double(params_module.MAX_TS)})",
        f"#define PHRC_MIN_TS_G {c_string(f'{params_module.MIN_TS:g}')}",
        f"#define PHRC_MAX_TS_G {c_string(f'{params_module.MAX_TS:g}')}",
        f"#define PHRC_MAX_ABS_VELOCITY ({c_double(controller_module.MAX_ABS_VELOCITY)})",
        f"#define PHRC_MAX_ABS_FORCE ({c_double(controller_module.MAX_ABS_FORCE)})",
        f"#define PHRC_MAX_ABS_VELOCITY_G "
        f"{c_string(f'{controller_module.MAX_ABS_VELOCITY:g}')}",
        f"#define PHRC_MAX_ABS_FORCE_G {c_string(f'{controller_module.MAX_ABS_FORCE:g}')}",
        f"#define PHRC_MAX_SAMPLES_PER_STEP {int(slave_module.MAX_SAMPLES_PER_STEP)}",
        f"#define PHRC_TIME_TOL ({c_double(slave_module.TIME_TOL)})",
        "",
        "/* parameters, in PARAMETERS order; Booleans as 0.0 / 1.0 */",
        f"#define PHRC_N_PARAMS {len(names)}",
        "enum { " + ", ".join(f"PHRC_P_{n}" for n in names) + " };",
        "static const char *const PHRC_PARAM_NAMES[PHRC_N_PARAMS] = {"
        + ", ".join(c_string(n) for n in names) + "};",
        "static const char *const PHRC_PARAM_UNITS[PHRC_N_PARAMS] = {"
        + ", ".join(c_string(PARAMETERS[n][1]) for n in names) + "};",
        "static const double PHRC_PARAM_DEFAULTS[PHRC_N_PARAMS] = {",
        *[f"    {c_double(PARAMETERS[n][0])}," for n in names],
        "};",
        "/* p: > 0, n: >= 0, r: finite, b: Boolean, T: in [MIN_TS, MAX_TS] */",
        "static const char PHRC_PARAM_RULES[PHRC_N_PARAMS] = {"
        + ", ".join(f"'{RULES[PARAMETERS[n][2]]}'" for n in names) + "};",
        "#define PHRC_FILL_PARAMS(p, v) do { \\",
        *[(f"    (p)->{n} = (v)[PHRC_P_{n}] != 0.0; \\" if PARAMETERS[n][2] == "bool"
           else f"    (p)->{n} = (v)[PHRC_P_{n}]; \\") for n in names],
        "} while (0)",
        "",
        "/* Table 2.1: RULES[i][j], i over dF_h (P, Z, N), j over v (P, Z, N) */",
        "static const double PHRC_RULES[3][3] = {",
        *["    {" + ", ".join(c_double(r) for r in row) + "}," for row in FUZZY_RULES],
        "};",
        "",
        f"#define PHRC_N_INPUTS {len(C_INPUTS)}",
        "static const double PHRC_INPUT_STARTS[PHRC_N_INPUTS] = {"
        + ", ".join(c_double(start) for *_, start in slave_module.INPUTS) + "};",
        "static const char *const PHRC_OUTPUT_NAMES[] = {"
        + ", ".join(c_string(n) for n in outputs) + "};",
        "",
        "/* variables by value reference: P Real parameter, B Boolean parameter (index in",
        " * PARAMETERS), U Real input, O Real output (index in its group) */",
        f"#define PHRC_N_VARS {len(variables)}",
        "static const struct { const char *name; char kind; int index; } "
        "PHRC_VARS[PHRC_N_VARS] = {",
        *[f"    {{{c_string(name)}, '{kind}', {idx}}}, /* vr {vr} */"
          for vr, name, kind, idx in variables],
        "};",
        "#endif",
        "",
    ]
    return "\n".join(lines)


def build_native_controller(out_dir, compiler, win64_compiler=None):
    """Compile the C controller and write ``out_dir/HapticControllerNative.fmu`` (linux64,
    and win64 with ``win64_compiler``); returns its path, raises ``NativeBuildError``."""
    return build_native_fmu(NATIVE_CONTROLLER, out_dir, compiler, win64_compiler)


NATIVE_CONTROLLER = NativeFMU(
    model_identifier=MODEL_IDENTIFIER, source_dir=SOURCE_DIR, sources=SOURCES, headers=HEADERS,
    generated=GENERATED, generation_tool="phri-cosim controller_fmu/native (C)",
    description_note="; native C implementation, bit-identical to HapticController",
    slave=_slave_variables, header=generated_header)
