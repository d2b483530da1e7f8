"""FMI 3.0 variable types as the engine's FMI 2.0 type classes.

The engine works with the four FMI 2.0 type classes (Real, Integer, Boolean, String). An FMI
3.0 variable of the types that map onto them one to one is given its FMI 2.0 class as
``type``, and ``FMUModel.fmi3_types`` keeps its FMI 3.0 name: Float64 is Real, Int32 Integer,
Boolean and String are themselves. So pre-flight compares types across the standards (a
Float64 output drives a Real input; an Int32 one an Integer input) and the master sets and
gets them with one call per type. The other FMI 3.0 types (Float32, Int8 .. UInt64,
Enumeration, which FMI 3.0 gets and sets as Int64, Binary, Clock) and arrays keep a name the
engine does not take, so pre-flight refuses a connection, binding or recording of them.
"""

def is_fmi3(model):
    """Whether ``model`` (an ``FMUModel``) is an FMI 3.0 FMU."""
    return model.fmi_version == "3.0"


FMI2_CLASS_OF = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean", "String": "String"}
FMI3_NAME_OF = {v: k for k, v in FMI2_CLASS_OF.items()}


def unsupported_name(fmi3_type):
    """The ``type`` the engine gives an FMI 3.0 variable it does not take."""
    return f"{fmi3_type} (FMI 3.0)"


def normalise(md):
    """Give each variable of the FMI 3.0 description ``md`` its engine type (in place);
    returns {name: its FMI 3.0 type}."""
    original = {}
    for var in md.modelVariables:
        original[var.name] = var.type
        scalar = not getattr(var, "dimensions", None)
        if var.type in FMI2_CLASS_OF and scalar:
            var.type = FMI2_CLASS_OF[var.type]
        else:
            var.type = unsupported_name(var.type if scalar else f"{var.type} array")
    return original


def type_label(model, var):
    """The variable's type as its own standard names it (``Float64``, ``Real``)."""
    return model.fmi3_types.get(var.name, var.type)
