"""What a run keeps of an ``.ssp``'s SystemStructure.ssd between processes
(``engine/ssd_kept.py``): the unresolved ``System`` ``ssp.system_of`` derives, kept as
plain data with the archive's extraction-cache entry and read back as the same records by
a later read of the same bytes, which then parses no XML; a corrupt or stale kept form is
parsed again, and an SSD outside the cache, or one whose bindings read ``.ssv`` files, is
parsed every time."""

import json
import os
import zipfile
from pathlib import Path

import pytest

from orchestrator.engine import extract_cache as X
from orchestrator.engine import records, ssd_kept, ssp, untrusted_xml
from orchestrator.study.data import SSP

# what the shipped system does not have: every connector type, one without a type, no
# system description, no stop time, every parameter type (a Real of -0.0, an Integer, a
# Boolean, a String with markup), a later binding overriding an earlier one, and both
# interfaces named
RICH = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription
  xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
  xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
  xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
  xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations" version="1.0" name="rich">
  <ssd:System name="rich">
    <ssd:Elements>
      <ssd:Component name="a" type="application/x-fmu-sharedlibrary" source="resources/a.fmu"
        implementation="ModelExchange">
        <ssd:Connectors>
          <ssd:Connector name="x" kind="output"><ssc:Real unit="m"/></ssd:Connector>
          <ssd:Connector name="n" kind="output"><ssc:Integer/></ssd:Connector>
          <ssd:Connector name="on" kind="input"><ssc:Boolean/></ssd:Connector>
          <ssd:Connector name="label" kind="parameter"><ssc:String/></ssd:Connector>
          <ssd:Connector name="plain" kind="inout"/>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding><ssd:ParameterValues>
            <ssv:ParameterSet version="1.0" name="first"><ssv:Parameters>
              <ssv:Parameter name="k"><ssv:Real value="-0.0"/></ssv:Parameter>
              <ssv:Parameter name="m"><ssv:Integer value="-3"/></ssv:Parameter>
              <ssv:Parameter name="b"><ssv:Boolean value="true"/></ssv:Parameter>
            </ssv:Parameters></ssv:ParameterSet>
          </ssd:ParameterValues></ssd:ParameterBinding>
          <ssd:ParameterBinding><ssd:ParameterValues>
            <ssv:ParameterSet version="1.0" name="second"><ssv:Parameters>
              <ssv:Parameter name="m"><ssv:Integer value="7"/></ssv:Parameter>
              <ssv:Parameter name="s"><ssv:String value="&lt;a &amp; b&gt;"/></ssv:Parameter>
              <ssv:Parameter name="r"><ssv:Real value="1e-300"/></ssv:Parameter>
            </ssv:Parameters></ssv:ParameterSet>
          </ssd:ParameterValues></ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="b" source="resources/b.fmu" implementation="CoSimulation"/>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="a" startConnector="x" endElement="b" endConnector="u"/>
      <ssd:Connection startElement="b" startConnector="y" endElement="a" endConnector="on"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0.5">
    <ssd:Annotations><ssc:Annotation type="com.opensimulationplatform"><osp:Algorithm>
      <osp:FixedStepAlgorithm baseStepSize="0.001"/></osp:Algorithm></ssc:Annotation>
    </ssd:Annotations>
  </ssd:DefaultExperiment>
</ssd:SystemStructureDescription>
"""


def _same(a, b):
    """The same system: equal records (``==``) with the same ``repr`` (a value's type and
    ``-0.0`` show there), components and parameters in the same order."""
    assert a == b
    assert repr(a) == repr(b)
    assert list(a.components) == list(b.components)
    for name, comp in a.components.items():
        assert list(comp.parameters) == list(b.components[name].parameters)


def _archive(path, ssd_text):
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr(ssp.SSD_NAME, ssd_text)
    return path


@pytest.fixture(scope="module")
def archives(tmp_path_factory):
    """{name: .ssp}: the shipped system, the shipped system written again (its bindings
    inline and in .ssv files), and the rich one."""
    folder = tmp_path_factory.mktemp("archives")
    system = ssp.read_system(SSP, resolve=False)
    for comp in system.components.values():
        comp.parameters = comp.parameters or {"k": ssp.Parameter("k", "Real", 0.1)}
    found = {"shipped": Path(SSP), "rich": _archive(folder / "rich.ssp", RICH)}
    for ssv in (False, True):
        found[f"written{' ssv' if ssv else ''}"] = ssp.write_ssp(
            system, folder / f"written_{ssv}.ssp", include_fmus=False, ssv=ssv)
    return found


def _new_process(monkeypatch):
    for name in ("_checked", "_digests", "_member_names"):
        monkeypatch.setattr(X, name, {})


@pytest.fixture
def parses(monkeypatch):
    """The XML files parsed from now on."""
    seen = []
    real = untrusted_xml.parse_xml_file
    monkeypatch.setattr(untrusted_xml, "parse_xml_file",
                        lambda path: seen.append(os.path.basename(path)) or real(path))
    return seen


def test_the_kept_form_gives_the_system_parsing_gives(archives, extract_cache_folder):
    for archive in archives.values():
        system = ssp.read_system(archive, resolve=False)
        ssd = os.path.join(system._extracted.dir, ssp.SSD_NAME)
        parsed = ssp.parse_ssd(ssd, resolve=False)
        again = ssd_kept.from_data(
            json.loads(json.dumps(ssd_kept.to_data(parsed, ssd, os.path.dirname(ssd)))), ssd,
            os.path.dirname(ssd), ssp)
        _same(parsed, again)
        assert system.origin == str(archive)  # read_system names the archive
        _same(parsed, records.replace(system, origin=parsed.origin))
    rich = ssp.parse_ssd(_archive_ssd(archives["rich"], extract_cache_folder), resolve=False)
    a = rich.components["a"]
    assert [k.type for k in a.connectors] == ["Real", "Integer", "Boolean", "String", "Real"]
    assert [(p.name, p.value) for p in a.parameters.values()] == [
        ("k", -0.0), ("m", 7), ("b", True), ("s", "<a & b>"), ("r", 1e-300)]
    assert repr(a.parameters["k"].value) == "-0.0" and rich.experiment.stop_time is None


def _archive_ssd(archive, cache):
    return os.path.join(cache, X.file_sha256(archive), ssp.SSD_NAME)


def test_the_comparison_sees_a_value_of_another_type(archives):
    system = ssp.read_system(archives["rich"], resolve=False)
    other = ssp.read_system(archives["rich"], resolve=False)
    other.components["a"].parameters["m"].value = 7.0  # == 7, but a Real
    with pytest.raises(AssertionError):
        _same(system, other)


def test_a_second_read_builds_the_kept_system_and_parses_nothing(archives, extract_cache_folder,
                                                                 monkeypatch, parses):
    for name in ("shipped", "rich", "written"):
        first = ssp.read_system(archives[name], resolve=False)
        assert parses == [ssp.SSD_NAME]
        _new_process(monkeypatch)
        second = ssp.read_system(archives[name], resolve=False)
        assert parses == [ssp.SSD_NAME]  # nothing parsed
        _same(first, second)
        assert second.origin == str(archives[name]) and second._extracted.cached
        parses.clear()
    assert sorted(p.name.split("-")[0] for p in (extract_cache_folder / X.KEPT).iterdir()) \
        == ["ssd"] * 3


def test_a_system_with_ssv_files_or_outside_the_cache_is_parsed_every_time(
        archives, extract_cache_folder, tmp_path, monkeypatch, parses):
    for _ in range(2):
        _new_process(monkeypatch)
        system = ssp.read_system(archives["written ssv"], resolve=False)
        assert any(c.parameters for c in system.components.values())
    assert parses.count(ssp.SSD_NAME) == 2 and any(p.endswith(".ssv") for p in parses)
    assert not (extract_cache_folder / X.KEPT).exists()
    bare = tmp_path / "rich.ssd"
    bare.write_text(RICH)
    parses.clear()
    for _ in range(2):
        _new_process(monkeypatch)
        ssp.read_system(bare, resolve=False)
    assert parses == ["rich.ssd"] * 2 and not (extract_cache_folder / X.KEPT).exists()


@pytest.mark.parametrize("spoil", ["truncated", "other form", "other version"])
def test_a_corrupt_or_stale_kept_system_is_parsed_again(archives, extract_cache_folder,
                                                        monkeypatch, parses, spoil):
    first = ssp.read_system(archives["rich"], resolve=False)
    kept = extract_cache_folder / X.KEPT / f"{ssd_kept.KIND}-{X.file_sha256(archives['rich'])}.json"
    text = kept.read_text()
    if spoil == "truncated":
        kept.write_text(text[:-10])
    elif spoil == "other form":  # a connector of five fields
        whole = json.loads(text)
        whole["data"][3][0][3][0].append("more")
        kept.write_text(json.dumps(whole))
    else:
        monkeypatch.setattr(ssd_kept, "KEPT_VERSION", [ssd_kept.FORMAT + 1])
    _new_process(monkeypatch)
    again = ssp.read_system(archives["rich"], resolve=False)
    assert parses == [ssp.SSD_NAME] * 2
    _same(first, again)
    _new_process(monkeypatch)  # kept again, whole
    _same(first, ssp.read_system(archives["rich"], resolve=False))
    assert parses == [ssp.SSD_NAME] * 2


def test_a_changed_entry_is_extracted_again_and_its_system_is_the_archives(
        archives, extract_cache_folder, monkeypatch):
    first = ssp.read_system(archives["rich"], resolve=False)
    ssd = Path(_archive_ssd(archives["rich"], extract_cache_folder))
    ssd.write_text(RICH.replace('name="rich">', 'name="planted">'))
    _new_process(monkeypatch)
    again = ssp.read_system(archives["rich"], resolve=False)
    assert again.name == "rich" and 'name="planted"' not in ssd.read_text()
    _same(first, again)


def test_only_a_system_of_a_checked_entry_is_kept(archives, extract_cache_folder, monkeypatch):
    monkeypatch.setenv(X.ENV, "0")
    ssp.read_system(archives["rich"], resolve=False)
    assert not (extract_cache_folder / X.KEPT).exists()
    monkeypatch.setenv(X.ENV, str(extract_cache_folder))
    system = ssp.read_system(archives["rich"], resolve=False)
    ssd = os.path.join(system._extracted.dir, ssp.SSD_NAME)
    assert X.kept(ssd_kept.KIND, "0" * 64, ssd_kept.KEPT_VERSION) is None
    assert not X.keep(ssd_kept.KIND, "0" * 64, ssd_kept.KEPT_VERSION,
                      ssd_kept.to_data(system_of_entry(ssd), ssd, os.path.dirname(ssd)))


def system_of_entry(ssd):
    return ssp.parse_ssd(ssd, resolve=False)
