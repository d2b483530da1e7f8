"""Prove that an extraction wrote nothing outside its folder.

``sealed_tmp(tmp_path, monkeypatch)`` sends every temporary directory of the code
under test (``tempfile``'s default and ``TMPDIR`` for child processes) to a folder
nested several levels deep inside an otherwise empty tree, and drops the FMU
extractions of this process and points the per-user extraction cache
(``orchestrator.engine.extract_cache``) into the same folder, so that archives are
extracted there too. A zip-slip member such as
``../../../x`` then lands inside the tree, where ``new_files()`` finds it, instead of
somewhere in ``/tmp`` that no test looks at. Absolute member names in the tests point
into the same tree (``box.root / "abs_escape.txt"``).
"""

import contextlib
import os
import tempfile
from pathlib import Path

DEPTH = 6  # deeper than any run of '..' a test member uses


class Box:
    def __init__(self, root, tmp):
        self.root = Path(root)
        self.tmp = Path(tmp)

    def files(self):
        """Every non-directory entry under the tree (links included), relative to it."""
        found = set()
        for here, dirs, names in os.walk(self.root):
            for n in names + [d for d in dirs if os.path.islink(os.path.join(here, d))]:
                found.add(os.path.relpath(os.path.join(here, n), self.root))
        return found


def tree_files(root):
    """The non-directory entries under ``root`` (links included), relative to it."""
    return Box(root, root).files()


@contextlib.contextmanager
def sealed_tmp(tmp_path, monkeypatch):
    """A ``Box`` whose tree must hold no file when the block ends."""
    import master_fmus

    from orchestrator.engine import extract_cache, fmu

    master_fmus.root()  # the test FMUs' own folder stays where it is
    root = Path(tmp_path) / "sealed"
    tmp = root.joinpath(*[f"d{i}" for i in range(DEPTH)], "tmp")
    tmp.mkdir(parents=True)
    with monkeypatch.context() as m:
        m.setenv("TMPDIR", str(tmp))
        m.setattr(tempfile, "tempdir", str(tmp))
        m.setattr(fmu, "_extract_root", None)
        m.setattr(fmu, "_extracted", {})
        m.setenv(extract_cache.ENV, str(tmp / "extract-cache"))
        m.setattr(extract_cache, "_checked", {})
        box = Box(root, tmp)
        try:
            yield box
        except BaseException as exc:  # report what was written along with the failure
            if box.files():
                exc.add_note(f"and files were written: {sorted(box.files())}")
            raise
    written = box.files()
    assert not written, f"files written during a refused extraction: {sorted(written)}"
