"""The shipped default system, ``table_transport.ssd`` and its archive ``table_transport.ssp``.

The FMUs are build output (``phri-cosim build`` writes them to ``fmus/``), so
neither file contains them: the components' sources ``resources/*.fmu`` are
looked up by file name in the FMU directories when they are not next to the
SSD (``orchestrator.engine.ssp.resolve_source``). The archive holds exactly the
``.ssd`` as ``SystemStructure.ssd``; ``write_default_archive()`` regenerates it
and a test checks the two agree. ``phri-cosim run --export-ssp PATH`` writes a
self-contained archive with the FMUs inside.
"""

import os

HERE_DIR = os.path.dirname(os.path.realpath(__file__))
SSD_FILE = os.path.join(HERE_DIR, "table_transport.ssd")
SSP_FILE = os.path.join(HERE_DIR, "table_transport.ssp")
_AS_PATH = {"HERE": HERE_DIR, "SSD": SSD_FILE, "SSP": SSP_FILE}


def __getattr__(name):
    """``HERE``, ``SSD`` and ``SSP``: the ``*_DIR``/``*_FILE`` strings as ``pathlib.Path``s
    (pathlib imported when one is asked for; the run path uses the strings)."""
    if name in _AS_PATH:
        from ...engine.paths import as_path

        return as_path(_AS_PATH[name])
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def write_default_archive(ssd=SSD_FILE, ssp=SSP_FILE):
    """Rebuild ``table_transport.ssp`` from ``table_transport.ssd`` (deterministic bytes);
    any ``ssd``/``ssp`` pair, the shipped planar system's too. The member is stamped as
    every archive we write (``zipstamp.member_info``), at ``FIXED_EPOCH`` whatever
    ``SOURCE_DATE_EPOCH`` says, so the committed file does not depend on the environment."""
    import zipfile

    from ...engine.zipstamp import FIXED_EPOCH, member_info

    with zipfile.ZipFile(ssp, "w") as zf, open(ssd, "rb") as fh:
        zf.writestr(member_info("SystemStructure.ssd", FIXED_EPOCH), fh.read())
    return ssp
