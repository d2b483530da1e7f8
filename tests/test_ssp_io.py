"""SSP 1.0 reading and writing: the shipped system, round trips, .ssv files, what is
rejected (with the message), safe archive extraction and FMU source resolution."""

import os
import stat
import zipfile
from pathlib import Path

import master_fmus as mf
import pytest
from sealed_tree import tree_files

from orchestrator import SystemDescriptionError
from orchestrator.engine import archive as A
from orchestrator.engine import ssp as S
from orchestrator.study.data import SSD, SSP, write_default_archive
from orchestrator.study.data import SSP as DEFAULT_SYSTEM

SSD_HEAD = ('<?xml version="1.0" encoding="UTF-8"?>\n<ssd:SystemStructureDescription '
            'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
            'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
            'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
            'version="1.0" name="t">')


def ssd_file(tmp_path, body, name="s.ssd"):
    p = tmp_path / name
    p.write_text(SSD_HEAD + body + "</ssd:SystemStructureDescription>")
    return p


def component(name="a", source="a.fmu", inner=""):
    return f'<ssd:Component name="{name}" source="{source}">{inner}</ssd:Component>'


def system(elements, connections=""):
    return (f'<ssd:System name="s"><ssd:Elements>{elements}</ssd:Elements>'
            f"<ssd:Connections>{connections}</ssd:Connections></ssd:System>")


# -- the shipped default system ---------------------------------------------------------

def test_shipped_archive_holds_exactly_the_shipped_ssd(tmp_path):
    with zipfile.ZipFile(SSP) as zf:
        assert zf.namelist() == ["SystemStructure.ssd"]
        assert zf.read("SystemStructure.ssd") == SSD.read_bytes()
    regenerated = write_default_archive(SSD, tmp_path / "again.ssp")
    assert regenerated.read_bytes() == SSP.read_bytes()  # deterministic, so the commit is current


def test_shipped_system_contents():
    system_ = S.read_system(DEFAULT_SYSTEM, resolve=False)
    assert list(system_.components) == ["plant", "controller"]
    assert [str(c) for c in system_.connections] == [
        "controller.F_r_cmd -> plant.F_r", "plant.v_meas -> controller.v_meas",
        "plant.F_r_meas -> controller.F_r_meas"]
    assert system_.bindings() == {"plant.scenario": "scenario1", "plant.seed": 0,
                                  "controller.Ts": 0.01, "controller.variable_impedance": True,
                                  "controller.internal_force_control": True}
    exp = system_.experiment
    assert (exp.start_time, exp.stop_time, exp.step_size) == (0.0, 12.0, 0.01)
    assert system_.components["plant"].connector("v_meas").unit == "m/s"


def test_shipped_sources_resolve_in_the_fmu_build_dir(tmp_path, monkeypatch, built_fmus):
    monkeypatch.chdir(tmp_path)  # no ./fmus here
    fmu_dir = Path(built_fmus["plant"]).parent
    monkeypatch.setenv("PHRI_COSIM_FMU_DIR", str(fmu_dir))
    resolved = S.read_system(SSP)
    assert resolved.components["plant"].path == (fmu_dir / "TableHumanPlant.fmu").resolve()
    # a source found nowhere: the message lists every place searched and the fixes
    monkeypatch.setenv("PHRI_COSIM_FMU_DIR", str(tmp_path / "nowhere"))
    ssd = tmp_path / "missing.ssd"
    ssd.write_text(SSD.read_text().replace("resources/TableHumanPlant.fmu",
                                           "resources/NoSuchPlant.fmu"))
    with pytest.raises(SystemDescriptionError) as info:
        S.read_system(ssd)
    msg = str(info.value)
    assert msg.startswith("component 'plant': FMU 'resources/NoSuchPlant.fmu' not found; "
                          f"looked in {tmp_path / 'resources' / 'NoSuchPlant.fmu'}, "
                          f"{tmp_path / 'nowhere' / 'NoSuchPlant.fmu'}, "
                          f"{tmp_path / 'fmus' / 'NoSuchPlant.fmu'}, ")
    # in the API's words; the CLI prints the same with its flag (cli_message)
    assert msg.endswith("Build the FMUs with `phri-cosim build`, set PHRI_COSIM_FMU_DIR, or pass "
                        "fmus={'plant': PATH} (or fmu_dirs=[DIR])")
    assert info.value.cli_message.endswith("set PHRI_COSIM_FMU_DIR, or pass --fmu plant=PATH")


# -- round trips --------------------------------------------------------------------------

def test_ssd_round_trip(tmp_path):
    original = S.read_system(SSD, resolve=False)
    S.write_ssd(original, tmp_path / "copy.ssd")
    again = S.read_system(tmp_path / "copy.ssd", resolve=False)
    assert again.components == original.components
    assert again.connections == original.connections
    assert again.experiment == original.experiment
    assert again.description == original.description


def test_ssp_archive_round_trip_with_fmus_and_ssv_files(tmp_path):
    ssd = mf.write_ssd(tmp_path, components={"a": mf.gain_fmu(), "b": mf.gain_fmu(),
                                             "c": mf.integrator_fmu()},
                       connections=[("a.y", "b.u"), ("b.y", "c.u")],
                       bindings={"a": {"k": ("Real", 3.5)}, "c": {"x0": ("Real", -1.0)}})
    system_ = S.read_system(ssd)
    for ssv in (False, True):
        out = S.write_ssp(system_, tmp_path / f"out_{ssv}.ssp", ssv=ssv)
        with zipfile.ZipFile(out) as zf:
            names = set(zf.namelist())
        expected = {"SystemStructure.ssd", "resources/mw_gain.fmu", "resources/mw_integrator.fmu"}
        if ssv:
            expected |= {"resources/a.ssv", "resources/c.ssv"}
        assert names == expected  # a and b share one copy of the gain FMU
        back = S.read_system(out)
        assert back.bindings() == {"a.k": 3.5, "c.x0": -1.0}
        assert back.connections == system_.connections
        assert back.components["a"].source == back.components["b"].source == \
            "resources/mw_gain.fmu"
        assert back.components["b"].path.read_bytes() == mf.gain_fmu().read_bytes()
        assert back.components["b"].path.parent.name == "resources"


def test_ssv_file_bindings_and_override_order(tmp_path):
    S.write_ssv("p", {"k": S.Parameter("k", "Real", 7.0), "n": S.Parameter("n", "Integer", 3)},
                tmp_path / "a.ssv")
    inline = ('<ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet version="1.0" '
              'name="q"><ssv:Parameters><ssv:Parameter name="k"><ssv:Real value="8"/>'
              '</ssv:Parameter><ssv:Parameter name="on"><ssv:Boolean value="true"/>'
              '</ssv:Parameter><ssv:Parameter name="s"><ssv:String value="x y"/>'
              "</ssv:Parameter></ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues>"
              "</ssd:ParameterBinding>")
    bindings = ('<ssd:ParameterBindings><ssd:ParameterBinding source="a.ssv"/>'
                f"{inline}</ssd:ParameterBindings>")
    p = ssd_file(tmp_path, system(component(inner=bindings)))
    sys_ = S.read_system(p, resolve=False)
    params = sys_.components["a"].parameters
    assert {k: (v.type, v.value) for k, v in params.items()} == {
        "k": ("Real", 8.0), "n": ("Integer", 3), "on": ("Boolean", True), "s": ("String", "x y")}


# -- what is rejected -----------------------------------------------------------------------

REJECTED = [
    (system(component(name="a.b")), "component 'a.b': component names must be non-empty and "
                                    "contain no '.'"),
    (system(component() + component()), "duplicate component name 'a'"),
    (system(component(), '<ssd:Connection startElement="a" startConnector="y" '
                         'endElement="z" endConnector="u"/>'),
     "connection a.y -> z.u names unknown component 'z'; components: a"),
    (system(component(), '<ssd:Connection startConnector="y" endElement="a" endConnector="u"/>'),
     "ssd:Connection y -> u: connections to the system's own connectors are not supported"),
    (system(component() + component("b"),
            '<ssd:Connection startElement="a" startConnector="y" endElement="b" '
            'endConnector="u"><ssc:LinearTransformation factor="2"/></ssd:Connection>'),
     "connection a.y -> b.u: transformations (LinearTransformation) are not supported"),
    (system('<ssd:System name="inner"/>'), "element ssd:System is not supported (only a flat "
                                           "system of ssd:Component FMUs)"),
    (system(component(inner='<ssd:ParameterBindings><ssd:ParameterBinding prefix="p."/>'
                            "</ssd:ParameterBindings>")),
     "parameter binding prefix 'p.' is not supported; name the variables in full"),
    (system(component(inner='<ssd:ParameterBindings><ssd:ParameterBinding source="no.ssv"/>'
                            "</ssd:ParameterBindings>")), "parameter file 'no.ssv' not found"),
    (system(component(inner='<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>'
                            '<ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>'
                            '<ssv:Parameter name="e"><ssv:Enumeration value="x"/>'
                            "</ssv:Parameter></ssv:Parameters></ssv:ParameterSet>"
                            "</ssd:ParameterValues></ssd:ParameterBinding>"
                            "</ssd:ParameterBindings>")),
     "parameter 'e' has type ssv:Enumeration, which phri-cosim does not support"),
    (system(component(inner='<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>'
                            '<ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>'
                            '<ssv:Parameter name="b"><ssv:Boolean value="yes"/>'
                            "</ssv:Parameter></ssv:Parameters></ssv:ParameterSet>"
                            "</ssd:ParameterValues></ssd:ParameterBinding>"
                            "</ssd:ParameterBindings>")),
     "parameter 'b' must be true or false, got 'yes'"),
    (system(component(inner='<ssd:Connectors><ssd:Connector name="y" kind="sideways">'
                            "<ssc:Real/></ssd:Connector></ssd:Connectors>")),
     "connector 'y' has kind 'sideways'; expected one of input, output, parameter"),
]


@pytest.mark.parametrize(("body", "message"), REJECTED)
def test_rejected_descriptions(tmp_path, body, message):
    with pytest.raises(SystemDescriptionError) as info:
        S.read_system(ssd_file(tmp_path, body), resolve=False)
    assert message in str(info.value)


def test_wrong_root_version_and_xml(tmp_path):
    p = tmp_path / "x.ssd"
    p.write_text('<SystemStructureDescription version="1.0" name="t"/>')
    with pytest.raises(SystemDescriptionError, match="the root element must be "
                                                     "ssd:SystemStructureDescription"):
        S.read_system(p)
    p.write_text(SSD_HEAD.replace('version="1.0"', 'version="2.0"')
                 + "</ssd:SystemStructureDescription>")
    with pytest.raises(SystemDescriptionError, match=r"SSP version '2\.0'; only SSP 1\.0"):
        S.read_system(p)
    p.write_text("<not xml")
    with pytest.raises(SystemDescriptionError, match="not well-formed XML"):
        S.read_system(p)
    with pytest.raises(SystemDescriptionError, match="system description '.*missing.ssp' not "
                                                     "found; give an .ssp archive or an .ssd"):
        S.read_system(tmp_path / "missing.ssp")
    archive = tmp_path / "empty.ssp"
    with zipfile.ZipFile(archive, "w") as zf:
        zf.writestr("other.ssd", "x")
    with pytest.raises(SystemDescriptionError, match="the archive holds no SystemStructure.ssd"):
        S.read_system(archive)


def test_sources_as_file_uris_and_unsupported_schemes(tmp_path):
    gain = mf.gain_fmu()
    p = ssd_file(tmp_path, system(component(source=gain.as_uri())))
    assert S.read_system(p).components["a"].path == gain.resolve()
    p = ssd_file(tmp_path, system(component(source="https://example.com/a.fmu")))
    with pytest.raises(SystemDescriptionError, match="only relative paths and file: URIs"):
        S.read_system(p)


# -- safe extraction ----------------------------------------------------------------------

def make_zip(path, members):
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data, mode in members:
            info = zipfile.ZipInfo(name)
            info.external_attr = mode << 16
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, data)
    return path


@pytest.mark.parametrize(("member", "mode", "why"), [
    ("{tmp}/abs_escape.txt", 0o100644, "is an absolute path"),
    ("../escape.txt", 0o100644, "contains '..'"),
    ("resources/../../escape.txt", 0o100644, "contains '..'"),
    ("C:/windows.txt", 0o100644, "is an absolute path"),
    ("link", stat.S_IFLNK | 0o777, "is a symbolic link"),
    ("fifo", stat.S_IFIFO | 0o644, "is not a regular file or directory"),
])
def test_unsafe_members_are_refused(tmp_path, member, mode, why):
    """Nothing is written anywhere in tmp_path, where every escape here would land."""
    member = member.format(tmp=tmp_path)
    archive = make_zip(tmp_path / "evil.ssp", [("SystemStructure.ssd", "x", 0o100644),
                                               (member, "data", mode)])
    dest = tmp_path / "d1" / "d2" / "dest"
    dest.mkdir(parents=True)
    before = tree_files(tmp_path)
    with pytest.raises(SystemDescriptionError) as info:
        A.safe_extract(archive, dest)
    assert str(info.value) == f"{archive}: refusing to extract member {member!r}: it {why}"
    assert tree_files(tmp_path) == before


def test_zip_bomb_and_limits(tmp_path, monkeypatch):
    bomb = make_zip(tmp_path / "bomb.ssp", [("zeros.bin", b"\0" * (8 * 2**20), 0o100644)])
    with pytest.raises(SystemDescriptionError, match=r"member 'zeros.bin' expands 8388608 bytes "
                                                     r"from \d+ \(ratio above 200\): refusing"):
        A.safe_extract(bomb, tmp_path / "d1")
    many = make_zip(tmp_path / "many.ssp", [(f"f{i}", "x", 0o100644) for i in range(5)])
    monkeypatch.setattr(A, "MAX_ARCHIVE_MEMBERS", 4)
    with pytest.raises(SystemDescriptionError, match="5 members, more than the limit of 4"):
        A.safe_extract(many, tmp_path / "d2")
    monkeypatch.setattr(A, "MAX_ARCHIVE_MEMBERS", 100)
    monkeypatch.setattr(A, "MAX_ARCHIVE_BYTES", 3)
    with pytest.raises(SystemDescriptionError, match="5 bytes uncompressed, more than the limit"):
        A.safe_extract(many, tmp_path / "d3")
    dup = make_zip(tmp_path / "dup.ssp", [("a.txt", "1", 0o100644), ("A.TXT", "2", 0o100644)])
    with pytest.raises(SystemDescriptionError, match="duplicate member 'A.TXT'"):
        A.safe_extract(dup, tmp_path / "d4")
    not_zip = tmp_path / "plain.ssp"
    not_zip.write_text("plain")
    with pytest.raises(SystemDescriptionError, match="not a readable zip archive"):
        S.read_system(not_zip)


def test_extracted_archive_is_removed_with_the_system(tmp_path, monkeypatch):
    """Without the per-user extraction cache: a temporary folder, removed with the last
    system read from it."""
    from orchestrator.engine import extract_cache

    monkeypatch.setenv(extract_cache.ENV, "0")
    ssd = mf.write_ssd(tmp_path, components={"a": mf.gain_fmu()}, connections=[])
    out = S.write_ssp(S.read_system(ssd), tmp_path / "a.ssp")
    loaded = S.read_system(out)
    where = Path(loaded._extracted.dir)
    assert (where / "SystemStructure.ssd").is_file()
    copy = loaded.copy()
    del loaded
    assert where.is_dir()  # the copy keeps it alive
    assert copy.components["a"].path.is_file()
    del copy
    import gc

    gc.collect()
    assert not where.exists()
    assert os.path.exists(out)


def test_a_copy_equals_a_deep_copy_and_shares_nothing_a_run_changes(built_fmus):
    """``System.copy`` (a batch host's copy per run) is equal to ``copy.deepcopy``, field
    for field, and binding, checking or exporting the copy leaves the original alone."""
    import copy as copy_module

    from orchestrator.engine.simulate import bind_parameters, load_system
    from orchestrator.study.data import SSP

    original = load_system(SSP, {r: built_fmus[r] for r in ("plant", "controller")})
    extracted = original.__dict__.pop("_extracted", None)
    deep = copy_module.deepcopy(original)
    if extracted is not None:
        original._extracted = extracted
    dup = original.copy()
    assert getattr(dup, "_extracted", None) is extracted  # the archive is shared
    for field in ("name", "components", "connections", "experiment", "origin", "base_dir"):
        assert getattr(dup, field) == getattr(deep, field), field
    assert dup.components is not original.components
    assert dup.experiment is not original.experiment
    for name, comp in dup.components.items():
        first = original.components[name]
        assert comp is not first and comp.parameters is not first.parameters
        assert comp.connectors is not first.connectors
        assert all(a is not b for a, b in zip(comp.connectors, first.connectors, strict=True))
        assert all(comp.parameters[k] is not first.parameters[k] for k in comp.parameters)
    before = copy_module.deepcopy(original.components)
    bind_parameters(dup, {"plant.seed": 7, "controller.b0": 15.0})
    next(iter(dup.components.values())).connectors.clear()
    for p in dup.components["plant"].parameters.values():
        p.value = "changed"
    dup.experiment.stop_time = 99.0
    assert original.components == before and original.experiment == deep.experiment


def test_with_binding_changes_one_binding_of_a_copy_and_leaves_the_original_alone(built_fmus):
    """``System.with_binding`` (a reseeded batch run's system): the copy's binding has the
    new value, every other binding and field equals the original's, and the original
    (the host's kept configuration) still has its own value."""
    import copy as copy_module

    from orchestrator.engine.simulate import load_system
    from orchestrator.study.data import SSP

    original = load_system(SSP, {r: built_fmus[r] for r in ("plant", "controller")})
    seed = original.components["plant"].parameters["seed"]
    old = seed.value
    before = copy_module.deepcopy(original.components)
    dup = original.with_binding("plant", "seed", 12345)
    assert dup.components["plant"].parameters["seed"].value == 12345
    assert original.components["plant"].parameters["seed"] is seed and seed.value == old
    assert original.components == before
    assert dup.connections == original.connections and dup.experiment == original.experiment
    for name, comp in dup.components.items():
        for k, p in comp.parameters.items():
            if (name, k) != ("plant", "seed"):
                assert p.value == original.components[name].parameters[k].value, (name, k)
    assert dup.with_binding("plant", "seed", 7).components["plant"].parameters["seed"].value \
        == 7 and dup.components["plant"].parameters["seed"].value == 12345
