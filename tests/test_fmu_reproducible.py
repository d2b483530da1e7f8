"""Reproducible archives (orchestrator/fmukit/reproducible.py), on small hand-made zips;
tests/test_fmu_build.py compares two real builds byte for byte."""

import zipfile

import pytest

from orchestrator.fmukit.reproducible import (
    FIXED_EPOCH,
    ReproducibleError,
    build_epoch,
    content_guid,
    normalize,
)

DESCRIPTION = ('<?xml version="1.0"?>\n<fmiModelDescription fmiVersion="2.0" modelName="M" '
               'guid="{GUID}" generationDateAndTime="{DATE}"/>\n')


def _fmu(path, members, when=(2024, 5, 6, 7, 8, 10), guid="1234", date="2024-05-06T07:08:10Z"):
    """An FMU-like zip with ``members`` ({name: bytes}) in the given order and time."""
    with zipfile.ZipFile(path, "w") as zf:
        for name, data in members.items():
            zf.writestr(zipfile.ZipInfo(name, when), data)
        zf.writestr(zipfile.ZipInfo("modelDescription.xml", when),
                    DESCRIPTION.replace("GUID", guid).replace("DATE", date))
    return path


def _description(path):
    with zipfile.ZipFile(path) as zf:
        return zf.read("modelDescription.xml").decode(), zf.infolist()


def test_order_times_and_guid_do_not_depend_on_the_build(tmp_path):
    """Other member order, other times, other random GUID: the same bytes after normalize."""
    a = _fmu(tmp_path / "a.fmu", {"b/2.txt": b"two", "a/1.txt": b"one"})
    b = _fmu(tmp_path / "b.fmu", {"a/1.txt": b"one", "b/2.txt": b"two"},
             when=(2025, 1, 1, 0, 0, 0), guid="9999", date="2025-01-01T00:00:00Z")
    assert a.read_bytes() != b.read_bytes()
    guid_a = normalize(a, epoch=FIXED_EPOCH)
    guid_b = normalize(b, epoch=FIXED_EPOCH)
    assert a.read_bytes() == b.read_bytes()
    assert guid_a == guid_b and guid_a.startswith("{") and guid_a != "{1234}"
    text, infos = _description(a)
    assert f'guid="{guid_a}"' in text and 'generationDateAndTime="1980-01-01T00:00:00Z"' in text
    assert [i.filename for i in infos] == ["modelDescription.xml", "a/1.txt", "b/2.txt"]
    assert {i.date_time for i in infos} == {(1980, 1, 1, 0, 0, 0)}
    normalize(a, epoch=FIXED_EPOCH)
    assert a.read_bytes() == b.read_bytes()  # idempotent: a second pass changes nothing


def test_another_content_gives_another_guid(tmp_path):
    a = normalize(_fmu(tmp_path / "a.fmu", {"a/1.txt": b"one"}), epoch=FIXED_EPOCH)
    b = normalize(_fmu(tmp_path / "b.fmu", {"a/1.txt": b"One"}), epoch=FIXED_EPOCH)
    c = normalize(_fmu(tmp_path / "c.fmu", {"a/2.txt": b"one"}), epoch=FIXED_EPOCH)
    assert len({a, b, c}) == 3
    assert content_guid({"x": b"1"}) != content_guid({"x": b"2"})


def test_native_guid_is_kept(tmp_path):
    """The native FMUs compile their GUID in: normalize must not replace it."""
    path = _fmu(tmp_path / "n.fmu", {"binaries/x.so": b"\x7fELF"}, guid="native")
    assert normalize(path, derive_guid=False, epoch=FIXED_EPOCH) == "{native}"
    assert 'guid="{native}"' in _description(path)[0]


def test_source_date_epoch(tmp_path, monkeypatch):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")  # 2023-11-14T22:13:20Z
    assert build_epoch() == 1700000000
    path = normalize(_fmu(tmp_path / "a.fmu", {"a": b"1"})) and tmp_path / "a.fmu"
    text, infos = _description(path)
    assert 'generationDateAndTime="2023-11-14T22:13:20Z"' in text
    assert {i.date_time for i in infos} == {(2023, 11, 14, 22, 13, 20)}
    assert build_epoch({"SOURCE_DATE_EPOCH": "12"}) == FIXED_EPOCH  # zip cannot go before 1980
    assert build_epoch({}) == FIXED_EPOCH
    with pytest.raises(ReproducibleError, match="SOURCE_DATE_EPOCH='yesterday'"):
        build_epoch({"SOURCE_DATE_EPOCH": "yesterday"})


def test_not_an_fmu(tmp_path):
    path = tmp_path / "x.zip"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("a", b"1")
    with pytest.raises(ReproducibleError, match="x.zip has no modelDescription.xml"):
        normalize(path)


def test_bytecode_does_not_depend_on_what_the_building_process_imported():
    """marshal marks objects by their reference counts, so pycs compiled in a process that
    imported numpy differed from a bare process's (a build from the CLI against one from a
    test); compile_pycs compiles in a child of fixed state."""
    import subprocess
    import sys
    from pathlib import Path

    source = Path(__file__).resolve().parents[1] / "plant_fmu" / "core" / "scenario.py"
    probe = ("import hashlib, sys{extra}; from orchestrator.fmukit.bytecode import compile_pycs; "
             f"src = open({str(source)!r}, 'rb').read(); "
             "print(hashlib.sha256(compile_pycs([('resources/s.py', src)])[0]).hexdigest())")
    digests = {subprocess.run([sys.executable, "-c", probe.format(extra=extra)], check=True,
                              capture_output=True, text=True).stdout
               for extra in ("", ", numpy, pandas")}
    assert len(digests) == 1
