"""What a command-line run no longer pays for at its start: the engine's records made
without ``dataclasses``' code generation (the same ``__init__``, ``repr``, ``==``, hash and
frozenness), a scenario's TOML parsed once per text (``study.startup_cache``), an FMU of the
extraction cache screened from its entry (no ``zipfile``), and the second ``run`` of the
same system importing none of ``zipfile``, ``tomllib``, ``tempfile``, ``shutil``,
``datetime``, ``secrets``, ``hashlib`` (OpenSSL), ``platform``, ``pyexpat`` (it parses no
XML: ``tests/test_kept_description.py``), nor the engine's modules for FMI 3.0, event rows,
input files, archives it writes and untrusted XML."""

import dataclasses
import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from orchestrator.engine import digest, fmu, records
from orchestrator.engine import extract_cache as X
from orchestrator.engine import ssp as S
from orchestrator.study import startup_cache

ROOT = Path(__file__).resolve().parent.parent


def _pair(frozen):
    """The same class as a dataclass and as a record."""

    def body():
        class K:
            a: int
            b: float = 0.5
            c: list = None  # replaced below by a factory
            d: str = "x"

            def __post_init__(self):
                object.__setattr__(self, "seen", self.a * 2)
        return K

    d, r = body(), body()
    d.c = dataclasses.field(default_factory=list)
    r.c = records.field(default_factory=list)
    return dataclasses.dataclass(frozen=frozen)(d), records.record(frozen=frozen)(r)


@pytest.mark.parametrize("frozen", [False, True])
def test_a_record_behaves_as_the_dataclass_of_the_same_class(frozen):
    D, R = _pair(frozen)
    for args, kwargs in [((1,), {}), ((1, 2.0), {"d": "y"}), ((), {"a": 3, "c": [1]})]:
        d, r = D(*args, **kwargs), R(*args, **kwargs)
        assert repr(d) == repr(r)  # the qualname differs only by the class's own
        assert [getattr(d, n) for n in "abcd"] == [getattr(r, n) for n in "abcd"]
        assert d.seen == r.seen == d.a * 2  # __post_init__ ran
    assert R(1) == R(1) and R(1) != R(2) and R(1).__eq__(D(1)) is NotImplemented
    assert R(1).c is not R(1).c  # a factory's default is made per instance
    assert "c" not in R.__dict__ and R.b == 0.5  # as a dataclass leaves its class
    assert R.__match_args__ == D.__match_args__ == ("a", "b", "c", "d")
    for bad_args, bad_kwargs in [((), {}), ((1, 2, 3, 4, 5), {}), ((1,), {"a": 1}),
                                 ((1,), {"e": 1})]:
        with pytest.raises(TypeError):
            D(*bad_args, **bad_kwargs)
        with pytest.raises(TypeError):
            R(*bad_args, **bad_kwargs)
    if frozen:
        r = R(1)
        with pytest.raises(dataclasses.FrozenInstanceError):
            r.a = 2
        with pytest.raises(dataclasses.FrozenInstanceError):
            del r.a
        assert hash(R(1, c=(1,))) == hash(R(1, c=(1,))) == hash((1, 0.5, (1,), "x"))
    else:
        r = R(1)
        r.a = 5
        assert r.a == 5 and R.__hash__ is D.__hash__ is None  # unhashable, as a dataclass
    replaced = records.replace(R(1, d="q"), a=4)
    assert replaced == R(4, d="q") and replaced.seen == 8
    assert records.fields(R) == ("a", "b", "c", "d")


def test_a_record_refuses_what_a_dataclass_refuses():
    class Bad:
        a: int = 1
        b: int

    with pytest.raises(TypeError, match="non-default argument 'b'"):
        records.record(Bad)


def test_the_engine_records_keep_their_reprs_and_equality():
    c = S.Connector("x", "output")
    assert repr(c) == "Connector(name='x', kind='output', type='Real', unit=None)"
    assert c == S.Connector("x", "output", "Real") and c != S.Connector("x", "input")
    k = S.Connection("a", "y", "b", "u")
    assert {k, S.Connection("a", "y", "b", "u")} == {k}  # frozen: hashable
    with pytest.raises(dataclasses.FrozenInstanceError):
        k.start_element = "z"


@pytest.fixture
def cache(extract_cache_folder):
    """A fresh extraction cache folder (the conftest's ``extract_cache_folder``)."""
    return extract_cache_folder


def test_a_toml_table_is_parsed_once_and_read_back_equal(cache, monkeypatch):
    text = ('name = "t"\nduration = 4.0\nwaypoints = [[0.0, 0.1], [1.5, -0.0], '
            '[3.0, 1e-300]]\nnested = {k = 1, f = 0.1}\n')
    first = startup_cache.toml_loads(text)
    assert first == tomllib.loads(text)
    entries = os.listdir(cache / startup_cache.SUBDIR)
    assert len(entries) == 1
    # another process (this one, forgetting its memo) reads the entry, no TOML parser
    monkeypatch.setattr(startup_cache, "_memo", {})
    monkeypatch.setitem(sys.modules, "tomllib", None)  # an import of it would fail
    again = startup_cache.toml_loads(text)
    assert again == first and again is not first
    assert [type(v) for v in again["nested"].values()] == [int, float]
    assert str(again["waypoints"][1][1]) == "-0.0"  # the sign of zero kept


def test_bad_toml_and_dates_are_never_kept(cache):
    with pytest.raises(tomllib.TOMLDecodeError):
        startup_cache.toml_loads("name = \n")
    dated = 'name = "d"\nwhen = 1979-05-27\n'
    assert startup_cache.toml_loads(dated) == tomllib.loads(dated)
    folder = cache / startup_cache.SUBDIR
    assert not folder.exists() or os.listdir(folder) == []


def test_a_scenario_through_the_cache_is_the_scenario_of_tomllib(cache):
    from plant_fmu.core import load_scenario

    for name in ("scenario1", "scenario2"):
        assert load_scenario(name, toml_loads=startup_cache.toml_loads) == load_scenario(name)
        assert load_scenario(name, toml_loads=startup_cache.toml_loads) == load_scenario(name)


def _shape(e):
    """A parsed element's tree as plain data: tag, attributes in order, text, tail, children."""
    return (e.tag, list(e.attrib.items()), e.text, e.tail, [_shape(c) for c in e])


def test_an_fmu_of_the_cache_is_screened_from_its_entry(cache, native_plant_fmu, monkeypatch):
    path = Path(native_plant_fmu)
    from_zip = fmu._screen_data(path)[0]  # no entry yet: the archive is opened
    model = fmu.FMUModel(path)
    names = model._names()
    model.unzipdir  # noqa: B018 (makes the cache's entry)
    entry = X.existing(model.sha256)
    assert entry is not None
    assert X.member_names(entry) == names  # the archive's names, recorded in the manifest
    opened = []
    real = __import__("zipfile").ZipFile
    monkeypatch.setattr("zipfile.ZipFile", lambda *a, **k: opened.append(a) or real(*a, **k))
    from_entry = fmu._screen_data(path)[0]
    assert opened == []
    assert _shape(from_entry) == _shape(from_zip)
    fresh = fmu.FMUModel(path)
    fresh.__dict__.pop("_member_names", None)
    assert fresh._names() == names and opened == []
    # an entry of an older manifest (no member names) is made again, not trusted
    manifest = Path(entry) / X.MANIFEST
    data = json.loads(manifest.read_text())
    del data["names"]
    manifest.write_text(json.dumps(data))
    monkeypatch.setattr(X, "_checked", {})
    assert X.existing(model.sha256) is None


PROBE = """
import json, sys
from orchestrator.cli import main
code = main(sys.argv[1:])
gone = sorted({m.split(".")[0] for m in sys.modules} & {
    "zipfile", "tomllib", "tempfile", "shutil", "datetime", "secrets", "bz2", "lzma",
    "hashlib", "_hashlib", "platform", "pyexpat"} | {
    m.rpartition(".")[2] for m in sys.modules if m.startswith("orchestrator.engine.")} & {
    "events", "inputs", "fmi3", "fmi3_me", "zipstamp", "untrusted_xml"})
print(json.dumps({"code": code, "imported": gone}))
"""


def test_a_second_run_of_a_system_imports_none_of_what_its_cache_holds(
        tmp_path, native_plant_fmu, native_controller_fmu):
    """The first run makes the cache's entries (and imports them to extract, and parses the
    system's SSD and the FMUs' modelDescription.xml); the second, a fresh process, finds
    everything in the cache: it parses no XML (no ``pyexpat``, no ``untrusted_xml``)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]), "PHRI_COSIM_FORK": "0",
        X.ENV: str(tmp_path / "cache")}
    args = [sys.executable, "-c", PROBE, "run", "--scenario", "scenario1", "--controller",
            "VIC+IFC", "--fmu", f"plant={native_plant_fmu}", "--fmu",
            f"controller={native_controller_fmu}"]
    seen = []
    for i in range(2):
        proc = subprocess.run([*args, "--out", str(tmp_path / f"run{i}")], capture_output=True,
                              text=True, env=env, timeout=300, cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr
        seen.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    assert "zipfile" in seen[0]["imported"]  # the probe sees what is imported
    assert {"pyexpat", "untrusted_xml"} <= set(seen[0]["imported"])
    assert seen[1] == {"code": 0, "imported": []}, seen
    assert (tmp_path / "run0" / "timeseries.csv").read_bytes() == \
        (tmp_path / "run1" / "timeseries.csv").read_bytes()


def test_the_platform_string_is_platforms_and_kept(cache, monkeypatch):
    import platform

    expected = platform.platform()
    assert startup_cache.platform_string() == expected
    stored = json.loads((cache / startup_cache.PLATFORM_FILE).read_text())
    assert list(stored.values()) == [expected]
    monkeypatch.setitem(sys.modules, "platform", None)  # an import of it would fail
    assert startup_cache.platform_string() == expected
    # another machine's (another kernel release) is worked out, and both are kept
    real = os.uname()
    monkeypatch.setattr(os, "uname", lambda: os.uname_result(
        (real.sysname, real.nodename, real.release + "-other", real.version, real.machine)))
    monkeypatch.delitem(sys.modules, "platform")
    assert startup_cache.platform_string().startswith(real.sysname)
    assert len(json.loads((cache / startup_cache.PLATFORM_FILE).read_text())) == 2


def test_the_dist_info_listing_is_kept_until_a_listed_folder_changes(cache, tmp_path):
    """run.json's versions are listed once and read back while the directories listed
    are as they were; a folder installed into one of them (its modification time moves)
    is listed again, and a directory changed within ``RACY_S`` is never kept."""
    from orchestrator.study.record import _scan_dist_info

    site = tmp_path / "site"
    (site / "Old_Pkg-1.0.dist-info").mkdir(parents=True)
    other = tmp_path / "other"
    other.mkdir()
    entries = [str(site), str(tmp_path / "missing"), str(other)]
    scans = []

    def scan(listed):
        scans.append(list(listed))
        return _scan_dist_info(listed)

    assert startup_cache.dist_info_versions(entries, scan) == {"old_pkg": "1.0"}
    assert not (cache / startup_cache.DIST_INFO_FILE).exists()  # just made: not kept
    past = 1_000_000_000
    for d in (site, other):
        os.utime(d, (past, past))
    assert startup_cache.dist_info_versions(entries, scan) == {"old_pkg": "1.0"}
    assert (cache / startup_cache.DIST_INFO_FILE).exists() and len(scans) == 2
    assert startup_cache.dist_info_versions(entries, scan) == {"old_pkg": "1.0"}
    assert len(scans) == 2  # read back, not listed again
    (other / "New_Pkg-2.0.dist-info").mkdir()  # an install: other's mtime moves
    assert startup_cache.dist_info_versions(entries, scan) == {"old_pkg": "1.0",
                                                                "new_pkg": "2.0"}
    assert len(scans) == 3
    (site / "Old_Pkg-1.0.dist-info").rename(site / "Old_Pkg-1.1.dist-info")  # an upgrade
    assert startup_cache.dist_info_versions(entries, scan) == {"old_pkg": "1.1",
                                                                "new_pkg": "2.0"}
    # a listing kept for other directories (another sys.path) is not used
    assert startup_cache.dist_info_versions(entries[:1], scan) == {"old_pkg": "1.1"}


def test_run_json_versions_keep_platforms_figures():
    import platform

    from orchestrator.study.record import package_versions, prefetch_versions

    prefetch_versions()  # git status started now, read by the next package_versions
    got = package_versions()
    assert (got["python"], got["platform"]) == (platform.python_version(), platform.platform())
    if (ROOT / ".git").exists():
        assert len(got["git"]["commit"]) == 40 and isinstance(got["git"]["dirty"], bool)


def test_a_files_digest_is_kept_and_refused_once_the_file_changes(cache, tmp_path,
                                                                   monkeypatch):
    import hashlib

    def kept():
        folder = cache / X.DIGESTS
        return [json.loads(f.read_text()) for f in folder.iterdir()] if folder.exists() else []

    f = tmp_path / "a.bin"
    f.write_bytes(b"x" * 5000)
    first = X.file_sha256(f)
    assert first == hashlib.sha256(b"x" * 5000).hexdigest()
    assert kept() == []  # just written: its ctime may still move
    monkeypatch.setattr(X, "RACY_S", -1.0)  # as if it were older
    monkeypatch.setattr(X, "_digests", {})
    assert X.file_sha256(f) == first
    [stored] = kept()
    assert stored["path"] == os.path.realpath(f) and stored["version"][4] == first
    # another process: the digest from the file, nothing hashed
    monkeypatch.setattr(X, "_digests", {})
    monkeypatch.setitem(sys.modules, "hashlib", None)
    assert X.file_sha256(f) == first
    monkeypatch.delitem(sys.modules, "hashlib")
    # the same size and modification time written back: the change time moved, hashed again
    st = os.stat(f)
    f.write_bytes(b"y" * 5000)
    os.utime(f, ns=(st.st_atime_ns, st.st_mtime_ns))
    monkeypatch.setattr(X, "_digests", {})
    assert X.file_sha256(f) == hashlib.sha256(b"y" * 5000).hexdigest()
    # a kept digest under another path's name is not taken for that path's
    other = tmp_path / "b.bin"
    other.write_bytes(b"x" * 5000)
    digest_file = X._digest_file(str(cache), os.path.realpath(f))
    os.replace(digest_file, X._digest_file(str(cache), os.path.realpath(other)))
    monkeypatch.setattr(X, "_digests", {})
    monkeypatch.setitem(sys.modules, "hashlib", None)  # it would have to hash: it cannot
    with pytest.raises(ImportError):
        X.file_sha256(other)


def test_at_most_max_digests_are_kept_the_oldest_go(cache, tmp_path, monkeypatch):
    monkeypatch.setattr(X, "RACY_S", -1.0)
    monkeypatch.setattr(X, "MAX_DIGESTS", 3)
    for i in range(5):
        f = tmp_path / f"{i}.bin"
        f.write_bytes(bytes([i]) * 10)
        X.file_sha256(f)
        digest_file = X._digest_file(str(cache), os.path.realpath(f))
        os.utime(digest_file, ns=(i * 10**9, i * 10**9))  # stored in this order
    kept = sorted(json.loads(p.read_text())["path"] for p in (cache / X.DIGESTS).iterdir())
    assert kept == sorted(os.path.realpath(tmp_path / f"{i}.bin") for i in (2, 3, 4))


def test_the_short_data_hash_is_sha256():
    import hashlib

    for data in (b"", b"abc", os.urandom(70000)):
        assert digest.sha256(data).hexdigest() == hashlib.sha256(data).hexdigest()


def test_a_refused_run_leaves_no_git_status_running(tmp_path):
    """A run whose configuration is refused writes no run.json: the git status started for
    it is ended and reaped, not left to the garbage collector."""
    import orchestrator
    from orchestrator.study import record

    with pytest.raises(orchestrator.ConfigError):
        orchestrator.run("no-such-scenario", "SIC", 0, out=tmp_path / "o",
                         fmus={"plant": "/nonexistent/p.fmu"})
    assert record._prefetched is None
    record.prefetch_versions()
    proc = record._prefetched[1]
    record.drop_prefetched()
    assert record._prefetched is None
    assert proc is None or proc.returncode is not None  # reaped


def test_run_jsons_git_status_never_writes_the_checkouts_index(tmp_path, monkeypatch):
    """The git status of run.json takes no lock in the checkout: a run may end it at any
    moment (a refused configuration, Ctrl-C), and a plain ``git status`` refreshes a
    stat-dirty index under .git/index.lock, which a killed git leaves behind."""
    import time

    from orchestrator.study import record

    repo = tmp_path / "checkout"
    (repo / "orchestrator").mkdir(parents=True)
    (repo / "orchestrator" / "x.py").write_text("x = 1\n")
    git = ["git", "-C", str(repo), "-c", "user.email=t@t", "-c", "user.name=t"]
    for args in (["init", "-q"], ["add", "."], ["commit", "-qm", "x"]):
        subprocess.run(git + args, check=True)
    index = repo / ".git" / "index"

    def stat_dirty():  # the file's times change, not its content: git would refresh
        time.sleep(1.1)
        os.utime(repo / "orchestrator" / "x.py")
        return index.stat().st_mtime_ns

    before = stat_dirty()
    subprocess.run(git + ["status", "--porcelain=v2", "--", "orchestrator"], check=True,
                   capture_output=True)
    assert index.stat().st_mtime_ns != before, "a plain git status did not refresh here"

    before = stat_dirty()
    monkeypatch.setattr(record, "_ROOT", str(repo))
    got = record._git_of(record._start_git_status())
    assert got is not None and got["dirty"] is False
    assert index.stat().st_mtime_ns == before  # no refresh: no lock taken


def test_run_jsons_git_process_gives_its_stdout_and_code_and_is_killed_at_its_timeout():
    """The process behind run.json's git status (``record._Piped``, posix_spawn and a pipe):
    its whole stdout and exit code, never its stderr; past the timeout it is killed and
    reaped, and its pipe is closed either way."""
    import time

    from orchestrator.study import record

    proc = record._Piped(["sh", "-c", "printf 'a\\nb'; echo oops >&2; exit 3"])
    assert proc.output(10.0) == "a\nb" and proc.returncode == 3
    assert proc._stdout is None
    start = time.monotonic()
    proc = record._Piped(["sleep", "30"])
    assert proc.output(0.2) is None
    assert time.monotonic() - start < 10.0 and proc.returncode == -9  # SIGKILL, reaped
    with pytest.raises(ChildProcessError):
        os.waitpid(proc.pid, os.WNOHANG)  # no zombie left
    proc.close()  # again: nothing


def test_a_scenario_name_is_read_once_a_scenario_file_every_time(tmp_path, monkeypatch):
    """The configuration, the parameter check and the run's id read a shipped scenario once
    per process; a scenario file is read again each time (it may change between runs of one
    process)."""
    from orchestrator.engine.errors import ConfigError
    from orchestrator.study import api, core_params
    from plant_fmu.core import scenario_text

    core_params._text_scenario.cache_clear()
    calls = []
    real = scenario_text.read_scenario
    monkeypatch.setattr(scenario_text, "read_scenario",
                        lambda spec, *a, **k: calls.append(spec) or real(spec, *a, **k))
    first = core_params.read_scenario("scenario1")
    assert core_params.read_scenario("scenario1") is first
    assert api._scenario_duration("scenario1") == first[3]
    plant = type("Plant", (), {"model_identifier": "TableHumanPlantNative"})()
    core_params.check_core_parameters({"plant": plant}, {"plant": {"scenario": "scenario1"}})
    assert calls == ["scenario1"]
    with pytest.raises(ConfigError, match="not-shipped"):  # still refused
        core_params.check_core_parameters({"plant": plant},
                                          {"plant": {"scenario": "not-shipped"}})
    path = tmp_path / "mine.toml"
    path.write_text('name = "mine"\nduration = 2.0\nwaypoints = [[0.0, 0.0], [1.0, 0.1]]\n')
    assert api._scenario_duration(str(path)) == 2.0
    path.write_text('name = "mine"\nduration = 3.5\nwaypoints = [[0.0, 0.0], [1.0, 0.1]]\n')
    assert api._scenario_duration(str(path)) == 3.5
    assert calls == ["scenario1", "not-shipped", str(path), str(path)]


def test_the_command_line_collects_less_but_still_collects_cyclic_garbage():
    """``cli.as_program`` (what ``phri-cosim`` does first): the objects made so far are
    left out of collections and young objects are collected every ``YOUNG_OBJECTS``
    allocations, with the collector still on: a reference cycle dropped afterwards is
    freed by an automatic collection once that many objects were allocated. In a fresh
    interpreter: it changes the collector of its whole process."""
    probe = """
import gc, sys, weakref
from orchestrator import cli
cli.as_program()
assert gc.isenabled() and gc.get_freeze_count() > 1000, gc.get_freeze_count()
assert gc.get_threshold()[0] == cli.YOUNG_OBJECTS > 700
class Node:
    pass
a, b = Node(), Node()
a.other, b.other = b, a
gone = weakref.ref(a)
del a, b
kept = [[] for _ in range(cli.YOUNG_OBJECTS // 2)]
assert gone() is not None  # fewer allocations than the threshold: not collected yet
kept += [[] for _ in range(cli.YOUNG_OBJECTS)]
assert gone() is None, "the cycle outlived a young collection"
"""
    proc = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, capture_output=True,
                          text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert proc.returncode == 0, proc.stderr
