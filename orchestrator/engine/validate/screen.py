"""The screen every check runs behind: an FMU refused before it is read or run."""


def screen(path):
    """Why ``path`` is refused before any check reads it with fmpy or runs it, or None.

    The screen of ``orchestrator.engine.fmu.fmi_version_of``: a safe archive (no ``..`` or
    absolute members, no links, no zip bomb) and a bounded, well-formed
    modelDescription.xml without DTD entities (docs/security.md).
    """
    from ..errors import SystemDescriptionError
    from ..fmu import fmi_version_of

    try:
        fmi_version_of(path)
    except SystemDescriptionError as exc:
        return str(exc)
    return None
