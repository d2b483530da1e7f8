"""The run path's paths as str (orchestrator.engine.paths): the strings and file URIs
pathlib makes, and the public attributes that are read as pathlib.Paths."""

import os
from pathlib import Path, PurePosixPath

import pytest

from orchestrator.engine import paths, ssp
from orchestrator.engine.fmu import FMUModel
from orchestrator.engine.paths import PathAttribute, file_uri, pure, real_file

PATHS = ["/a//b/./c/", "//x/y", "///x", "a/./b", "", ".", "./", "a/../b", "/", "b/",
         "/tmp/with space/per%cent#hash?q;semi", "/tmp/ünï/日本/\u00a0", "rel/../../x",
         "/tmp/a\\b", "~/x", "/tmp/x.fmu"]


@pytest.mark.skipif(os.name == "nt", reason="POSIX rules (Windows uses pathlib itself)")
@pytest.mark.parametrize("path", PATHS)
def test_pure_and_file_uri_are_pathlibs(path):
    assert pure(path) == str(PurePosixPath(path))
    assert pure(Path(path)) == str(PurePosixPath(path))  # an os.PathLike too
    if path.startswith("/"):
        assert file_uri(path) == Path(path).as_uri()
    else:
        with pytest.raises(ValueError):
            Path(path).as_uri()
        with pytest.raises(ValueError):
            file_uri(path)


def test_file_uri_of_undecodable_bytes_is_pathlibs():
    path = os.fsdecode(b"/tmp/\xff\xfe-raw")  # surrogate-escaped, as os.listdir gives it
    assert file_uri(path) == Path(path).as_uri() == "file:///tmp/%FF%FE-raw"


def test_a_path_attribute_is_read_as_a_path_and_kept_as_a_str(tmp_path):
    class Holder:
        where = PathAttribute("where_str")

    h = Holder()
    h.where = tmp_path / "x"
    assert h.where_str == str(tmp_path / "x") and isinstance(h.where_str, str)
    assert h.where == tmp_path / "x" and isinstance(h.where, Path)
    h.where = None
    assert h.where is None and h.where_str is None
    assert isinstance(Holder.where, PathAttribute)


def test_component_and_model_paths_stay_paths(tmp_path, native_plant_fmu):
    comp = ssp.Component("plant", "x.fmu", path=native_plant_fmu)
    assert comp.path == Path(native_plant_fmu) and comp.file == str(native_plant_fmu)
    assert comp == ssp.Component("plant", "x.fmu", path=str(native_plant_fmu))
    assert "path=PosixPath(" in repr(comp) or "path=WindowsPath(" in repr(comp)
    assert ssp.Component("c", "y.fmu").path is None
    link = tmp_path / "link.fmu"
    link.symlink_to(native_plant_fmu)
    model = FMUModel(link)
    assert model.path == Path(native_plant_fmu).resolve() == link.resolve()
    assert model.file == os.path.realpath(link) and model.info()["path"] == model.file


def test_replace_fmu_resolves_and_names_the_file_as_pathlib_did(tmp_path, native_plant_fmu):
    from orchestrator.study.data import SSP  # a Path, as it has been

    assert isinstance(SSP, Path) and str(SSP) == ssp.pure(SSP)
    system = ssp.read_system(SSP, resolve=False)
    link = tmp_path / "sub" / "my plant.fmu"
    link.parent.mkdir()
    link.symlink_to(native_plant_fmu)
    system.replace_fmu("plant", f"{tmp_path}//sub/./my plant.fmu")
    comp = system.component("plant")
    assert comp.path == link.resolve() and comp.source == "my plant.fmu"


@pytest.mark.skipif(os.name == "nt", reason="symbolic links")
def test_a_kept_real_path_is_realpaths_also_after_links_and_files_move(tmp_path, monkeypatch):
    """``real_file`` gives ``os.path.realpath``: also after a link is pointed elsewhere,
    or a file moved (the same inode) and the link pointed after it; for a file with two
    real paths (hard links), the one it knew while that one still is the file."""
    monkeypatch.setattr(paths, "_reals", {})
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    (a / "x.fmu").write_bytes(b"one")
    (b / "x.fmu").write_bytes(b"two")
    link = tmp_path / "link"
    link.symlink_to(a)
    via = str(link / "x.fmu")

    def check():
        real, st = real_file(via)
        assert real == os.path.realpath(via)
        assert (st.st_ino, st.st_size) == (os.stat(via).st_ino, os.stat(via).st_size)
        return real

    assert check() == str(a / "x.fmu")
    assert check() == str(a / "x.fmu")  # kept
    link.unlink()
    link.symlink_to(b)  # another file there: another inode
    assert check() == str(b / "x.fmu")
    link.unlink()
    link.symlink_to(a)
    check()
    c = tmp_path / "c"
    c.mkdir()
    os.rename(a / "x.fmu", c / "x.fmu")  # the same inode, size and mtime, elsewhere
    link.unlink()
    link.symlink_to(c)
    assert check() == str(c / "x.fmu")
    os.link(c / "x.fmu", b / "y.fmu")  # one file at two real paths
    link.unlink()
    link.symlink_to(b)
    os.unlink(b / "x.fmu")
    os.rename(b / "y.fmu", b / "x.fmu")
    real, _ = real_file(via)  # the one known before: a real path of the same file
    assert real == str(c / "x.fmu") and os.path.realpath(real) == real
    assert os.path.samefile(real, via)
    os.unlink(c / "x.fmu")  # gone: the one reached now
    assert check() == str(b / "x.fmu")
    with pytest.raises(FileNotFoundError):
        real_file(tmp_path / "missing.fmu")
