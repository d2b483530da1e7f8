"""The shipped default system, ``table_transport.ssd`` and its archive ``table_transport.ssp``.

The FMUs are build output (``phri-cosim build`` writes them to ``fmus/``), so
neither file contains them: the components' sources ``resources/*.fmu`` are
looked up by file name in the FMU directories when they are not next to the
SSD (``orchestrator.engine.ssp.resolve_source``). The archive holds exactly the
``.ssd`` as ``SystemStructure.ssd``; ``write_default_archive()`` regenerates it
and a test checks the two agree. ``phri-cosim run --export-ssp PATH`` writes a
self-contained archive with the FMUs inside.
"""

import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
SSD = HERE / "table_transport.ssd"
SSP = HERE / "table_transport.ssp"


def write_default_archive(ssd=SSD, ssp=SSP):
    """Rebuild ``table_transport.ssp`` from ``table_transport.ssd`` (deterministic bytes);
    any ``ssd``/``ssp`` pair, the shipped planar system's too."""
    info = zipfile.ZipInfo("SystemStructure.ssd", date_time=(2024, 1, 1, 0, 0, 0))
    info.compress_type = zipfile.ZIP_DEFLATED
    info.external_attr = 0o100644 << 16
    with zipfile.ZipFile(ssp, "w") as zf:
        zf.writestr(info, Path(ssd).read_bytes())
    return ssp
