"""The compiled step loop's cache by invalidation (orchestrator.engine.steploop).

The library is cached as ``steploop-<hash>.so``; the hash must cover everything the
library is built from. A copy of ``steploop.c`` is edited (a function added that
tells the builds apart), then the flags: each change builds a new library, which
has the change, and an unchanged source and flags reuse the cached one.
"""

import ctypes
from pathlib import Path

import pytest
from tools import needs_compiler

from orchestrator.engine import steploop

pytestmark = needs_compiler

MARKER = "\nint phri_steploop_marker(void) { return %s; }\n"


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """An empty cache directory, a copy of the source in use and no loaded library."""
    monkeypatch.delenv(steploop.ENV, raising=False)
    monkeypatch.setenv("PHRI_COSIM_CACHE", str(tmp_path / "cache"))
    source = tmp_path / "steploop.c"
    source.write_bytes(Path(steploop.SOURCE).read_bytes())
    monkeypatch.setattr(steploop, "SOURCE", source)
    monkeypatch.setattr(steploop, "_loaded", {})
    monkeypatch.setattr(steploop, "_failed", {})
    return tmp_path / "cache", source


def build():
    fn, why = steploop.run_function()
    assert why is None and fn is not None
    return steploop.cache_dir() / steploop.library_name()


def marker(path):
    return ctypes.CDLL(str(path)).phri_steploop_marker()


def libraries(directory):
    return sorted(p.name for p in directory.glob("steploop-*.so"))


def test_editing_the_source_builds_a_new_library(cache):
    directory, source = cache
    original = source.read_bytes()
    first = build()
    assert libraries(directory) == [first.name]
    source.write_bytes(original + (MARKER % "41").encode())
    second = build()
    assert second != first
    assert libraries(directory) == sorted([first.name, second.name])
    assert marker(second) == 41
    source.write_bytes(original + (MARKER % "42").encode())  # the same size, one byte off
    third = build()
    assert len({first, second, third}) == 3
    assert marker(third) == 42
    source.write_bytes(original + (MARKER % "41").encode())  # back: the cached one again
    assert build() == second
    assert len(libraries(directory)) == 3


def test_changing_the_flags_builds_a_new_library(cache, monkeypatch):
    directory, source = cache
    source.write_bytes(b"#ifndef MARK\n#define MARK 1\n#endif\n" + source.read_bytes()
                       + (MARKER % "MARK").encode())
    plain = build()
    assert marker(plain) == 1
    monkeypatch.setattr(steploop, "CFLAGS", (*steploop.CFLAGS, "-DMARK=7"))
    flagged = build()
    assert flagged != plain
    assert marker(flagged) == 7
    assert libraries(directory) == sorted([plain.name, flagged.name])


def test_an_unchanged_source_is_not_built_again(cache, monkeypatch, tmp_path):
    directory, _ = cache
    first = build()
    stamp = first.stat().st_mtime_ns
    steploop._loaded.clear()
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))  # a build would fail
    assert build() == first
    assert first.stat().st_mtime_ns == stamp


def test_another_source_is_built_under_its_own_name(cache, tmp_path):
    directory, _ = cache
    other = tmp_path / "other.c"
    other.write_text(MARKER % "5")
    lib, why = steploop.compiled(other, lambda path: ctypes.CDLL(str(path)))
    assert why is None and lib.phri_steploop_marker() == 5
    built = sorted(p.name for p in directory.glob("other-*.so"))
    assert built == [steploop.library_name(other)]
    assert libraries(directory) == []  # the step loop's own library is not built for it
    assert steploop.compiled(other, lambda path: pytest.fail("loaded again")) == (lib, None)
    other.write_text(MARKER % "6")  # edited: built and loaded anew
    lib2, why = steploop.compiled(other, lambda path: ctypes.CDLL(str(path)))
    assert why is None and lib2.phri_steploop_marker() == 6
    assert len(list(directory.glob("other-*.so"))) == 2
