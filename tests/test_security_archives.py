"""Hostile FMU and SSP archives and XML: each ends in a SystemDescriptionError (or a
pre-flight "FMU file" error) with a message naming the file and the problem, and
nothing is written outside the extraction folder (docs/security.md).

The base FMU is the C fault FMU of ``security_fmus`` (compiled here, a few ms);
cases already covered elsewhere are listed in docs/security.md, not repeated.
"""

import os
import re
import tempfile
import zipfile

import master_fmus as mf
import pytest
import security_fmus as sf
from sealed_tree import sealed_tmp
from tools import needs_compiler

import orchestrator
from orchestrator import FMUError, SystemDescriptionError
from orchestrator.engine import ssp as S
from orchestrator.engine.preflight import preflight
from orchestrator.engine.untrusted_xml import MAX_XML_BYTES
from orchestrator.study.data import SSP as DEFAULT_SYSTEM

LOL = ('<!DOCTYPE fmiModelDescription [<!ENTITY a "aaaaaaaaaa">'
       + "".join(f'<!ENTITY {chr(98 + i)} "' + f"&{chr(97 + i)};" * 10 + '">' for i in range(8))
       + "]>\n")
XXE = '<!DOCTYPE fmiModelDescription [<!ENTITY x SYSTEM "file:///etc/hostname">]>\n'


def base():
    return sf.fault_fmu()


def fmu_file_error(tmp_path, fmu):
    """The single pre-flight error of a one-component system around ``fmu``."""
    system = S.read_system(mf.write_ssd(tmp_path, components={"a": fmu}, connections=[]))
    report = preflight(system, step=0.01, stop=0.1)
    assert len(report.errors) == 1, report.table()
    return report.errors[0]


def with_doctype(doctype, ref_in="description"):
    """An edit putting ``doctype`` before the root and referencing its last entity in a
    variable's description or in an attribute of the root element."""
    entity = "i" if doctype is LOL else "x"

    def edit(xml):
        head, rest = xml.split("\n", 1)
        if ref_in == "description":
            rest = rest.replace('<ScalarVariable name="gain"',
                                f'<ScalarVariable name="gain" description="&{entity};"', 1)
        else:  # an attribute of the root element
            rest = rest.replace('generationTool="phri-cosim tests"',
                                f'generationTool="&{entity};"', 1)
        return head + "\n" + doctype + rest
    return edit


# -- FMU archives ----------------------------------------------------------------------

@needs_compiler
def test_truncated_fmu(tmp_path):
    data = base().read_bytes()
    for cut in (len(data) // 2, len(data) - 10):
        bad = tmp_path / f"cut{cut}.fmu"
        bad.write_bytes(data[:cut])
        c = fmu_file_error(tmp_path, bad)
        assert (c.check, c.detail) == ("FMU file", f"FMU {bad.name}: not a readable FMU (File is "
                                                   "not a zip file)")


@needs_compiler
def test_fmu_with_a_corrupt_member_is_refused_in_preflight(tmp_path):
    src = sf.edited(base(), "fault_big_resource", add=[("resources/data.bin", b"A" * 50_000)])
    raw = bytearray(src.read_bytes())
    at = raw.find(b"resources/data.bin") + len("resources/data.bin") + 20
    raw[at:at + 8] = b"\xff" * 8  # inside the member's compressed data
    bad = tmp_path / "corrupt.fmu"
    bad.write_bytes(bytes(raw))
    c = fmu_file_error(tmp_path, bad)
    assert c.check == "FMU file"
    assert c.detail.startswith(f"{bad}: member 'resources/data.bin' is corrupt (")


@pytest.mark.parametrize(("member", "why"), [
    ("../../escape_fmu.txt", "contains '..'"),
    ("resources/../../../escape_fmu.txt", "contains '..'"),
    ("{root}/escape_fmu_abs.txt", "is an absolute path"),
])
@needs_compiler
def test_fmu_member_escaping_the_extraction_folder_is_refused_in_preflight(
        tmp_path, monkeypatch, member, why):
    """Preflight and the master run with every temporary folder inside a sealed tree
    (tests/sealed_tree.py), where an escaping member would land: nothing is written."""
    with sealed_tmp(tmp_path, monkeypatch) as box:
        member = member.format(root=box.root)
        bad = sf.edited(base(), f"fault_escape_{abs(hash(member))}", add=[(member, b"pwned")])
        c = fmu_file_error(tmp_path, bad)
        assert (c.check, c.detail) == ("FMU file", f"{bad}: refusing to extract member "
                                                   f"{member!r}: it {why}")
        # and the master refuses to start: the same message, not a load error
        ssd = mf.write_ssd(tmp_path, name="escape.ssd", components={"a": bad}, connections=[])
        with pytest.raises(orchestrator.PreflightError, match=f"a: FMU file: {bad}: refusing"):
            orchestrator.run(system=ssd)


@needs_compiler
def test_fmu_zip_bomb_is_refused_before_extraction(tmp_path, monkeypatch):
    bomb = sf.edited(base(), "fault_bomb", add=[("resources/zeros", b"\0" * (16 * 2**20))])
    assert bomb.stat().st_size < 100_000
    c = fmu_file_error(tmp_path, bomb)
    assert c.check == "FMU file"
    assert c.detail == (f"{bomb}: member 'resources/zeros' expands 16777216 bytes from "
                        f"{zipfile.ZipFile(bomb).getinfo('resources/zeros').compress_size} "
                        "(ratio above 200): refusing")


@needs_compiler
def test_many_small_members_cannot_add_up_to_a_bomb(tmp_path):
    """Each member under the per-member threshold (1 MiB); the archive as a whole 200:1."""
    members = [(f"resources/z{i}", b"\0" * (2**20 - 1)) for i in range(80)]
    bomb = sf.edited(base(), "fault_many_small", add=members)
    c = fmu_file_error(tmp_path, bomb)
    assert c.check == "FMU file"
    assert re.fullmatch(rf"{bomb}: the archive expands to \d+ bytes from \d+ \(ratio above "
                        r"200\): refusing", c.detail), c.detail


@needs_compiler
def test_huge_model_description_is_refused_unparsed(tmp_path):
    pad = "<!-- " + os.urandom(MAX_XML_BYTES // 2).hex() + " -->"  # does not compress away
    big = sf.edited(base(), "fault_big_md",
                    edit_xml=lambda x: x.replace("<ModelVariables>", pad + "<ModelVariables>"))
    c = fmu_file_error(tmp_path, big)
    assert c.check == "FMU file"
    assert c.detail.startswith(f"FMU {big.name}: modelDescription.xml is ")
    assert c.detail.endswith(f"bytes, more than the limit of {MAX_XML_BYTES}")


@needs_compiler
def test_malformed_model_description(tmp_path):
    bad = sf.edited(base(), "fault_malformed", edit_xml=lambda x: x[:400])
    c = fmu_file_error(tmp_path, bad)
    assert c.check == "FMU file"
    assert c.detail.startswith(f"FMU {bad.name}: modelDescription.xml: not well-formed XML (")


@pytest.mark.parametrize("doctype", [LOL, XXE], ids=["entity-expansion", "external-entity"])
@pytest.mark.parametrize("where", ["description", "root"])
@needs_compiler
def test_model_description_entities_are_refused(tmp_path, doctype, where):
    name = f"fault_{'lol' if doctype is LOL else 'xxe'}_{where}"
    bad = sf.edited(base(), name, edit_xml=with_doctype(doctype, where))
    c = fmu_file_error(tmp_path, bad)
    assert c.check == "FMU file"
    assert c.detail.startswith(f"FMU {bad.name}: modelDescription.xml: declares XML entities "
                               "(DTD), which are refused")


@needs_compiler
def test_guid_mismatch_is_an_instantiate_error_naming_both_guids(tmp_path):
    other = sf.edited(base(), "fault_other_guid",
                      edit_xml=lambda x: x.replace(sf.FAULT_GUID, "{00000000-bad0-4bad-8bad-"
                                                                  "000000000000}"))
    ssd = mf.write_ssd(tmp_path, components={"a": other}, connections=[])
    with pytest.raises(FMUError, match=r"FMU 'a' \(fault_other_guid\.fmu\): fmi2Instantiate "
                                       r"failed: fault: GUID mismatch: modelDescription\.xml "
                                       r"says \{00000000-bad0") as info:
        orchestrator.run(system=ssd, stop_time=0.1)
    assert info.value.call == "fmi2Instantiate"
    assert len(info.value.result.timeseries) == 0
    # the unedited FMU instantiates and runs
    good = mf.write_ssd(tmp_path, name="good.ssd", components={"a": base()}, connections=[])
    assert orchestrator.run(system=good, stop_time=0.1).complete


# -- SSP archives -----------------------------------------------------------------------

def ssd_bytes():
    return zipfile.ZipFile(DEFAULT_SYSTEM).read(S.SSD_NAME)


def test_truncated_ssp(tmp_path):
    data = DEFAULT_SYSTEM.read_bytes()
    bad = tmp_path / "cut.ssp"
    bad.write_bytes(data[: len(data) // 2])
    with pytest.raises(SystemDescriptionError, match=r"cut\.ssp: not a readable zip archive"):
        S.read_system(bad)


def test_ssp_with_a_corrupt_member(tmp_path, monkeypatch):
    src = sf.zip_with(tmp_path / "src.ssp", [(S.SSD_NAME, ssd_bytes()),
                                             ("resources/data.bin", b"B" * 50_000)])
    raw = bytearray(src.read_bytes())
    at = raw.find(b"resources/data.bin") + len("resources/data.bin") + 20
    raw[at:at + 8] = b"\xff" * 8
    bad = tmp_path / "corrupt.ssp"
    bad.write_bytes(bytes(raw))
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))  # where the archive is extracted
    with pytest.raises(SystemDescriptionError,
                       match=r"corrupt\.ssp: member 'resources/data\.bin' is corrupt \("):
        S.read_system(bad)
    assert not list(scratch.iterdir())  # what was extracted before the bad member is gone


def test_ssp_member_clashing_with_a_directory(tmp_path):
    bad = sf.zip_with(tmp_path / "clash.ssp", [(S.SSD_NAME, ssd_bytes()), ("resources", b"1"),
                                               ("resources/a.fmu", b"2")])
    with pytest.raises(SystemDescriptionError, match=r"clash\.ssp: member 'resources/a\.fmu' "
                                                     r"cannot be extracted: 'resources' is "
                                                     r"a file"):
        S.read_system(bad)


def test_ssp_many_small_members_bomb(tmp_path):
    members = [(S.SSD_NAME, ssd_bytes())] + [(f"r/{i}", b"\0" * (2**20 - 1)) for i in range(80)]
    bomb = sf.zip_with(tmp_path / "bomb.ssp", members)
    with pytest.raises(SystemDescriptionError, match=r"bomb\.ssp: the archive expands to \d+ "
                                                     r"bytes from \d+ \(ratio above 200\): "
                                                     r"refusing"):
        S.read_system(bomb)


@pytest.mark.parametrize("doctype", [LOL, XXE], ids=["entity-expansion", "external-entity"])
def test_ssd_entities_are_refused(tmp_path, doctype):
    entity = "i" if doctype is LOL else "x"
    head, rest = ssd_bytes().decode().split("\n", 1)
    rest = rest.replace('description="Haptic controller', f'description="&{entity}; Haptic', 1)
    text = head + "\n" + doctype.replace("fmiModelDescription", "ssd:SystemStructureDescription") \
        + rest
    for path in (tmp_path / "e.ssd", tmp_path / "e.ssp"):
        if path.suffix == ".ssd":
            path.write_text(text)
        else:
            sf.zip_with(path, [(S.SSD_NAME, text.encode())])
        with pytest.raises(SystemDescriptionError, match=r"SystemStructure\.ssd|e\.ssd") as info:
            S.read_system(path, resolve=False)
        assert "declares XML entities (DTD), which are refused" in str(info.value)


def test_ssv_entities_are_refused(tmp_path):
    ssv = tmp_path / "p.ssv"
    ssv.write_text('<?xml version="1.0"?>\n' + XXE.replace("fmiModelDescription", "x")
                   + '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructure'
                     'ParameterValues" version="1.0" name="&x;"/>')
    with pytest.raises(SystemDescriptionError, match=r"p\.ssv: .*declares XML entities"):
        S.read_ssv(ssv)


@needs_compiler
def test_validate_refuses_a_hostile_archive_before_any_check_runs(tmp_path, monkeypatch):
    from orchestrator.engine.validate.fmu_checks import validate_fmu

    bad = sf.edited(base(), "fault_validate_escape", add=[("../../escape_validate.txt", b"x")])
    with sealed_tmp(tmp_path, monkeypatch):
        results = validate_fmu(str(bad))
    assert [r.check for r in results] == ["fmpy-validate", "fmutool-check", "runtime-smoke",
                                          "fmi2-rules"]
    for r in results:
        assert not r.passed
        assert r.details == [f"refused before checking: {bad}: refusing to extract member "
                             "'../../escape_validate.txt': it contains '..'"]
    entities = sf.edited(base(), "fault_validate_xxe", edit_xml=with_doctype(XXE))
    assert all(r.details[0].startswith("refused before checking: FMU fault_validate_xxe.fmu: "
                                       "modelDescription.xml: declares XML entities")
               for r in validate_fmu(str(entities)))


@needs_compiler
def test_unknown_xml_encoding_is_malformed_xml(tmp_path):
    """Found by test_security_fuzz: expat raised a raw LookupError."""
    bad = sf.edited(base(), "fault_encoding",
                    edit_xml=lambda x: x.replace('encoding="UTF-8"', 'encoding="TF-8"', 1))
    c = fmu_file_error(tmp_path, bad)
    assert c.detail.startswith(f"FMU {bad.name}: modelDescription.xml: not well-formed XML "
                               "(unknown encoding")
    ssd = tmp_path / "enc.ssd"
    ssd.write_bytes(ssd_bytes().replace(b'encoding="UTF-8"', b'encoding="TF-8"', 1))
    with pytest.raises(SystemDescriptionError, match=r"enc\.ssd: not well-formed XML \(unknown "
                                                     r"encoding"):
        S.read_system(ssd, resolve=False)


@needs_compiler
def test_unparseable_default_step_is_reported_not_raised(tmp_path):
    """Found by test_security_fuzz: preflight raised a raw ValueError."""
    bad = sf.edited(base(), "fault_step_text",
                    edit_xml=lambda x: x.replace('stepSize="0.01"', 'stepSize=""', 1))
    system = S.read_system(mf.write_ssd(tmp_path, components={"a": bad}, connections=[]))
    report = preflight(system, step=0.01, stop=0.1)
    [w] = [c for c in report.warnings if c.check == "communication step"]
    assert w.detail == "the FMU's DefaultExperiment stepSize '' is not a number; ignored"
