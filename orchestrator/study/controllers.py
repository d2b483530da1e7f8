"""The four controller configurations of Chapter 3, by name."""

from ..engine.errors import ConfigError

CONTROLLERS = {
    "SIC": {"variable_impedance": False, "internal_force_control": False},
    "VIC": {"variable_impedance": True, "internal_force_control": False},
    "SIC+IFC": {"variable_impedance": False, "internal_force_control": True},
    "VIC+IFC": {"variable_impedance": True, "internal_force_control": True},
}


def controller_switches(name):
    """The Boolean controller parameters that define controller ``name``."""
    try:
        return dict(CONTROLLERS[name])
    except KeyError:
        raise ConfigError(f"unknown controller {name!r}; choose one of "
                          f"{', '.join(CONTROLLERS)}{_did_you_mean(name)}") from None


def _did_you_mean(name):
    """'; did you mean 'VIC+IFC'?' for a near miss (other case, a typo), else ''."""
    import difflib

    text = str(name)
    close = [c for c in CONTROLLERS if c.lower() == text.lower()]  # only the case is off
    if not close:
        close = difflib.get_close_matches(text.upper(), list(CONTROLLERS), n=2, cutoff=0.6)
    return f"; did you mean {' or '.join(map(repr, close[:2]))}?" if close else ""
