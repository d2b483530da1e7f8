"""The per-user extraction cache (``orchestrator.engine.extract_cache``): an archive's
bytes extracted once and reused, never a half-written or changed entry, racing processes
sharing one entry, and the archive's own checks unchanged."""

import json
import os
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import master_fmus as mf
import pytest

from orchestrator import SystemDescriptionError
from orchestrator.engine import extract_cache as X
from orchestrator.engine import fmu
from orchestrator.engine import ssp as S

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def cache(extract_cache_folder):
    """A fresh extraction cache folder (the conftest's ``extract_cache_folder``)."""
    return extract_cache_folder


def _zip(path, members):
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return path


def _entries(folder):
    return sorted(n for n in os.listdir(folder) if not n.startswith("."))


def test_an_archive_is_extracted_once_and_its_entry_reused(cache, tmp_path, monkeypatch):
    archive = _zip(tmp_path / "a.zip", {"x.txt": "one", "sub/y.txt": "two"})
    digest = X.file_sha256(archive)
    entry = X.extracted(archive, digest)
    assert entry == str(cache / digest) and _entries(cache) == [digest]
    assert (Path(entry) / "sub" / "y.txt").read_text() == "two"
    manifest = json.loads((Path(entry) / X.MANIFEST).read_text())
    assert sorted(manifest["files"]) == ["sub/y.txt", "x.txt"]
    # a second process (this one, forgetting what it checked) finds it and extracts nothing
    monkeypatch.setattr(X, "_checked", {})
    calls = []
    monkeypatch.setattr("orchestrator.engine.archive.safe_extract",
                        lambda *a: calls.append(a))
    assert X.extracted(archive, digest) == entry and calls == []


@pytest.mark.parametrize("change", ["content", "added", "removed"])
def test_an_entry_that_differs_from_its_manifest_is_made_again(cache, tmp_path, monkeypatch,
                                                               change):
    """An FMU writing into its own folder (or a hand) changes an entry: the next process
    finds it differs and extracts the archive's files again."""
    archive = _zip(tmp_path / "a.zip", {"x.txt": "one", "sub/y.txt": "two"})
    digest = X.file_sha256(archive)
    entry = Path(X.extracted(archive, digest))
    if change == "content":
        (entry / "x.txt").write_text("ONE, and longer")
    elif change == "added":
        (entry / "sub" / "state.bin").write_bytes(b"left by a run")
    else:
        (entry / "sub" / "y.txt").unlink()
    monkeypatch.setattr(X, "_checked", {})
    again = Path(X.extracted(archive, digest))
    assert again == entry
    assert (again / "x.txt").read_text() == "one" and (again / "sub" / "y.txt").is_file()
    assert not (again / "sub" / "state.bin").exists()
    assert _entries(cache) == [digest]
    assert [n for n in os.listdir(cache) if n.startswith(".")] == []  # the old one removed


def test_a_changed_archive_is_a_new_entry(cache, tmp_path, monkeypatch):
    archive = _zip(tmp_path / "a.zip", {"x.txt": "one"})
    first = X.extracted(archive, X.file_sha256(archive))
    os.utime(archive, ns=(1, 1))
    _zip(archive, {"x.txt": "two"})
    second = X.extracted(archive, X.file_sha256(archive))
    assert first != second and (Path(second) / "x.txt").read_text() == "two"
    assert (Path(first) / "x.txt").read_text() == "one"


def test_an_archive_changed_while_extracted_makes_no_entry(cache, tmp_path, monkeypatch):
    archive = _zip(tmp_path / "a.zip", {"x.txt": "one"})
    digest = X.file_sha256(archive)
    from orchestrator.engine import archive as A

    real = A.safe_extract

    def and_change(src, dest):
        out = real(src, dest)
        _zip(archive, {"x.txt": "changed meanwhile"})
        return out

    monkeypatch.setattr(A, "safe_extract", and_change)
    assert X.extracted(archive, digest) is None
    assert os.listdir(cache) == []  # nothing published, the extraction removed


def test_a_refused_archive_leaves_nothing_in_the_cache(cache, tmp_path):
    """No entry and nothing of the archive in the cache; the caller's own extraction then
    refuses it with the message it always had."""
    archive = _zip(tmp_path / "bad.zip", {"ok.txt": "1", "../escape.txt": "2"})
    assert X.extracted(archive, X.file_sha256(archive)) is None
    assert os.listdir(cache) == []
    assert not (tmp_path / "escape.txt").exists()
    bad_fmu = _zip(tmp_path / "bad.fmu", {"modelDescription.xml": "<x/>", "../up.txt": "2"})
    with pytest.raises(SystemDescriptionError, match="contains '..'"):
        fmu._extract_dir(X.file_sha256(bad_fmu), bad_fmu)
    assert os.listdir(cache) == []


def test_a_cache_folder_that_cannot_hold_the_extraction_is_no_cache(cache, tmp_path,
                                                                   monkeypatch):
    """An extraction that fails in the cache's folder (here: writing a member fails, as on
    a full disk) makes no entry and leaves nothing there; the caller extracts as before."""
    archive = _zip(tmp_path / "a.zip", {"x.txt": "one"})
    from orchestrator.engine import archive as A

    def full(src, dest):
        os.makedirs(dest, exist_ok=True)
        raise SystemDescriptionError(f"{src}: member 'x.txt' cannot be extracted to {dest} "
                                     "(No space left on device)")

    monkeypatch.setattr(A, "safe_extract", full)
    assert X.extracted(archive, X.file_sha256(archive)) is None
    assert os.listdir(cache) == []


def test_pruning_keeps_the_recently_used_and_removes_dead_extractions(cache, tmp_path,
                                                                       monkeypatch):
    """Past ``MAX_ENTRIES`` the least recently used entries go, but not one used within
    ``PRUNE_AFTER_S``; an unfinished extraction older than ``STALE_TMP_S`` goes too."""
    monkeypatch.setattr(X, "MAX_ENTRIES", 3)
    old = time.time() - 2 * X.PRUNE_AFTER_S
    made = []
    for i in range(4):
        archive = _zip(tmp_path / f"a{i}.zip", {"x.txt": str(i)})
        made.append(Path(X.extracted(archive, X.file_sha256(archive))))
        if i < 2:  # the first two: last used long ago
            os.utime(made[-1], (old, old))
    dead = cache / ".tmp-0123456789abcdef-1-dead"
    dead.mkdir()
    os.utime(dead, (old, old))
    archive = _zip(tmp_path / "a4.zip", {"x.txt": "4"})
    made.append(Path(X.extracted(archive, X.file_sha256(archive))))
    # before the fifth: 4 entries, at most MAX_ENTRIES - 1 = 2 kept: the two old ones go
    assert sorted(_entries(cache)) == sorted(p.name for p in made[2:])
    assert not dead.exists()
    # all three left are recent: none is removed, even past the limit
    archive = _zip(tmp_path / "a5.zip", {"x.txt": "5"})
    X.extracted(archive, X.file_sha256(archive))
    assert len(_entries(cache)) == 4


def test_no_cache_when_turned_off_or_writable_by_others(tmp_path, monkeypatch):
    monkeypatch.setenv(X.ENV, "0")
    assert X.root() is None
    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o777)
    monkeypatch.setenv(X.ENV, str(shared))
    assert X.root() is None
    shared.chmod(0o700)
    assert X.root() == str(shared)


def test_racing_processes_share_one_whole_entry(cache, tmp_path):
    """Four processes extracting the same archive at once: one entry, each of them sees
    it whole, no leftover."""
    archive = _zip(tmp_path / "a.zip", {f"m{i}.bin": os.urandom(200_000) for i in range(20)})
    code = ("import sys, os; from orchestrator.engine import extract_cache as X; "
            "a = sys.argv[1]; e = X.extracted(a, X.file_sha256(a)); "
            "print(e, len(os.listdir(e)))")
    env = {**os.environ, X.ENV: str(cache),
           "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    procs = [subprocess.Popen([sys.executable, "-c", code, str(archive)], env=env,
                              stdout=subprocess.PIPE, text=True) for _ in range(4)]
    outs = [p.communicate(timeout=120)[0].split() for p in procs]
    assert all(p.returncode == 0 for p in procs)
    digest = X.file_sha256(archive)
    assert outs == [[str(cache / digest), "21"]] * 4  # 20 members and the manifest
    assert os.listdir(cache) == [digest]


def test_a_run_reads_the_system_and_its_fmus_from_the_cache(cache, tmp_path, monkeypatch):
    """An .ssp read twice: the second read extracts nothing, the FMUs inside are not hashed
    again (their digests are in the SSP entry's manifest), and the system is the same."""
    ssd = mf.write_ssd(tmp_path, components={"a": mf.gain_fmu()}, connections=[])
    out = S.write_ssp(S.read_system(ssd), tmp_path / "a.ssp")
    first = S.read_system(out)
    assert first._extracted.cached == str(cache / X.file_sha256(out))
    model = fmu.FMUModel.load(first.components["a"].path)
    assert Path(model.unzipdir).parent == cache  # the FMU's own entry
    monkeypatch.setattr(X, "_checked", {})
    monkeypatch.setattr(X, "_digests", {})
    monkeypatch.setattr(fmu, "_extracted", {})
    monkeypatch.setattr(fmu, "_models", {})
    from orchestrator.engine import archive as A

    extractions, hashed = [], []
    monkeypatch.setattr(A, "safe_extract", lambda *a: extractions.append(a))
    real_open = open

    def watched_open(path, *a, **k):
        if str(path).endswith(".fmu"):
            hashed.append(path)
        return real_open(path, *a, **k)

    second = S.read_system(out)
    with monkeypatch.context() as m:
        m.setattr("builtins.open", watched_open)
        again = fmu.FMUModel.load(second.components["a"].path)
        unzipdir = again.unzipdir
    assert again.sha256 == model.sha256 and unzipdir == model.unzipdir
    assert extractions == [] and hashed == []
    assert second.components.keys() == first.components.keys()
