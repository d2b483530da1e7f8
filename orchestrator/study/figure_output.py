"""How a report writes its figures: the file format (``png``, ``pdf``, ``svg``), the
resolution, and the progress to tick per figure (``phri-cosim report --format --dpi``).

The report code saves every figure through :func:`save` and names it by its PNG name;
:func:`save` writes it in the format of the report being written (:func:`writing`) and
returns the path it wrote, so the index links the file that exists. PDF and SVG carry no
creation date (matplotlib's default would stamp the time): one batch, one set of bytes.
"""

import contextvars
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

FORMATS = ("png", "pdf", "svg")
_NO_DATE = {"pdf": {"CreationDate": None}, "svg": {"Date": None}, "png": {}}


@dataclass(frozen=True)
class FigureOutput:
    format: str = "png"
    dpi: float | None = None  # None: each figure's own default (120 for 1D, 110 planar)
    progress: object = None  # an orchestrator.engine.progress.Progress, ticked per file

    def __post_init__(self):
        if self.format not in FORMATS:
            from .errors import ConfigError

            raise ConfigError(f"figure format {self.format!r}: give one of "
                              f"{', '.join(FORMATS)}")
        if self.dpi is not None and not 10 <= self.dpi <= 2400:
            from .errors import ConfigError

            raise ConfigError(f"--dpi {self.dpi:g}: give a resolution between 10 and 2400")


_CURRENT = contextvars.ContextVar("figure_output", default=None)
_DEFAULT = FigureOutput()


@contextmanager
def writing(output):
    """Figures saved inside this block follow ``output`` (a :class:`FigureOutput`)."""
    token = _CURRENT.set(output or FigureOutput())
    try:
        yield output
    finally:
        _CURRENT.reset(token)


def save(fig, path, default_dpi):
    """Save ``fig`` as ``path`` with the current format's suffix; returns the path written."""
    out = _CURRENT.get() or _DEFAULT
    path = Path(path).with_suffix(f".{out.format}")
    fig.savefig(path, dpi=out.dpi or default_dpi, metadata=_NO_DATE[out.format])
    tick(path.name)
    return path


def tick(name):
    """One more file of the report written (a figure, an animation): the progress line."""
    progress = (_CURRENT.get() or _DEFAULT).progress
    if progress is not None:
        progress.update(what=name)
