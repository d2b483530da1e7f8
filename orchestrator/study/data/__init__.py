"""The shipped default system, ``table_transport.ssd`` and its archive ``table_transport.ssp``.

The FMUs are build output (``phri-cosim build`` writes them to ``fmus/``), so
neither file contains them: the components' sources ``resources/*.fmu`` are
looked up by file name in the FMU directories when they are not next to the
SSD (``orchestrator.engine.ssp.resolve_source``). The archive holds exactly the
``.ssd`` as ``SystemStructure.ssd``; ``write_default_archive()`` regenerates it
and a test checks the two agree. ``phri-cosim run --export-ssp PATH`` writes a
self-contained archive with the FMUs inside.
"""

from pathlib import Path

HERE = Path(__file__).resolve().parent
SSD = HERE / "table_transport.ssd"
SSP = HERE / "table_transport.ssp"


def write_default_archive(ssd=SSD, ssp=SSP):
    """Rebuild ``table_transport.ssp`` from ``table_transport.ssd`` (deterministic bytes);
    any ``ssd``/``ssp`` pair, the shipped planar system's too. The member is stamped as
    every archive we write (``zipstamp.member_info``), at ``FIXED_EPOCH`` whatever
    ``SOURCE_DATE_EPOCH`` says, so the committed file does not depend on the environment."""
    import zipfile

    from ...engine.zipstamp import FIXED_EPOCH, member_info

    with zipfile.ZipFile(ssp, "w") as zf:
        zf.writestr(member_info("SystemStructure.ssd", FIXED_EPOCH), Path(ssd).read_bytes())
    return ssp
