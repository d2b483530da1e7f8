"""Progress of long work on stderr: ``orchestrator.engine.progress.Progress``, shared by
every long verb (batch, tune, report, validate, build)."""

from ..engine.progress import Progress

__all__ = ["Progress"]
