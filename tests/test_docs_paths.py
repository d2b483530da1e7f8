"""The docs name paths that exist and commands that work: every repository path in
README.md, fmus/README.md and docs/*.md exists (a glob matches something), and every
``phri-cosim`` command they show parses with the CLI's own parser; the cheap ones run."""

import contextlib
import io
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from orchestrator.cli import make_parser

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", ROOT / "fmus" / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
TOPS = ("controller_fmu/", "plant_fmu/", "orchestrator/", "tests/", "docs/", "doctools/",
        "benchmarks/", "examples/", "fmus/", ".ci/")
FILES = ("Makefile", "pyproject.toml", "README.md")
# build or run output, not in the checkout: fmus/*.fmu (phri-cosim build), results/, out/
OUTPUT = re.compile(r"^fmus/[^/]*\.fmu$|^fmus/\*\.fmu$")
SPAN = re.compile(r"`([^`\n]+)`")
DOC_LINKS = re.compile(r"^[\w-]+\.md$")  # a page named alone, beside the naming page
REPORT_PAGES = {"index.md"}  # the page phri-cosim report writes, not a page of docs/


def _spans(path):
    return SPAN.findall(path.read_text(encoding="utf-8"))


def _named_paths():
    """(doc, path) for every code span that names a repository path."""
    out = []
    for doc in DOCS:
        for span in _spans(doc):
            token = span.strip().rstrip(".,:;")
            if " " in token or any(c in token for c in "<>{}$=()"):
                continue
            token = token.split("::")[0]
            if token.startswith(TOPS) or token in FILES:
                out.append((doc, token))
            elif (doc.parent.name == "docs" and DOC_LINKS.match(token)
                  and token not in REPORT_PAGES):
                out.append((doc, f"docs/{token}"))
    return out


def _exists(token):
    token = token.rstrip("/")
    if OUTPUT.match(token):
        return True
    if any(c in token for c in "*?["):
        return any(ROOT.glob(token))
    path = ROOT / token
    if path.exists():
        return True
    # a dotted module or a name inside a file (`orchestrator/engine/ssp.py:write_ssd`)
    return (ROOT / token.split(":")[0]).exists()


def test_every_path_named_in_the_docs_exists():
    named = _named_paths()
    assert len(named) > 100  # the scan finds the docs' paths at all
    missing = sorted({f"{doc.relative_to(ROOT)}: {token}" for doc, token in named
                      if not _exists(token)})
    assert not missing, "paths named in the docs that do not exist:\n" + "\n".join(missing)


def _commands():
    """(doc, argv) of every ``phri-cosim ...`` command line in a shell block."""
    out = []
    for doc in DOCS:
        text = doc.read_text(encoding="utf-8")
        for block in re.findall(r"```(?:sh|bash|console)?\n(.*?)```", text, re.S):
            for line in block.replace("\\\n", " ").splitlines():
                line = line.split(" #")[0].strip()
                if (not line.startswith("phri-cosim ") or _synopsis(line)
                        or not re.fullmatch(r"[a-z]+", line.split()[1])):
                    continue  # not a command line (a synopsis, a program's output)
                out.append((doc, tuple(shlex.split(line)[1:])))
    return sorted(set(out))


def _synopsis(line):
    """A usage synopsis (FMU..., [--flag], a|b, VERB), not a command."""
    return "..." in line or "|" in line or "[" in line or "VERB" in line


def _mentions():
    """(doc, verb, flags) of every ``phri-cosim VERB --flag ...`` code span in the text."""
    out = []
    for doc in DOCS:
        for span in SPAN.findall(doc.read_text(encoding="utf-8")):
            words = span.split()[1:]
            if (span.startswith("phri-cosim ") and not _synopsis(span) and words
                    and re.fullmatch(r"[a-z]+", words[0])):  # a verb, not --help or prose
                flags = tuple(f.split("=")[0] for w in words[1:] if w.startswith("--")
                              for f in w.split("/"))
                out.append((doc, words[0], flags))
    return out


def _verbs():
    parser = make_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return parser, sub.choices


def test_every_command_in_the_docs_parses():
    """Each command line of a shell block is parsed by the CLI's parser: a renamed flag or
    verb, a dropped argument fails here."""
    commands = _commands()
    assert len(commands) > 30
    parser, _ = _verbs()
    bad = []
    for doc, argv in commands:
        try:
            with contextlib.redirect_stderr(io.StringIO()):
                parser.parse_args(list(argv))
        except SystemExit:
            bad.append(f"{doc.relative_to(ROOT)}: phri-cosim {' '.join(argv)}")
    assert not bad, "commands in the docs the CLI does not accept:\n" + "\n".join(bad)


def test_every_verb_and_flag_the_text_mentions_exists():
    """``phri-cosim run --export-ssp`` in a sentence: the verb and its flags exist."""
    mentions = _mentions()
    assert len(mentions) > 30
    _, verbs = _verbs()
    bad = []
    for doc, verb, flags in mentions:
        known = {o for a in verbs[verb]._actions for o in a.option_strings} if verb in verbs \
            else None
        if known is None or set(flags) - known:
            bad.append(f"{doc.relative_to(ROOT)}: phri-cosim {verb} {' '.join(flags)}")
    assert not bad, "verbs or flags in the docs the CLI does not have:\n" + "\n".join(bad)


CHEAP = {("list", "scenarios"), ("list", "controllers"), ("list", "parameters"),
         ("validate", "--rules")}


@pytest.mark.parametrize("argv", sorted(CHEAP))
def test_the_cheap_commands_in_the_docs_run(argv):
    shown = {a for _, a in _commands()} | {(v, *f) for _, v, f in _mentions()}
    assert argv in shown, f"phri-cosim {' '.join(argv)} is not in the docs"
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", *argv], capture_output=True,
                          text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert len(proc.stdout.splitlines()) >= 3


def test_every_verb_has_a_description_and_readable_usage():
    """``phri-cosim VERB --help`` says what the verb does, and no metavar repeats (the
    ``--out DIR DIR`` of a positional and a flag sharing one name)."""
    for verb, p in _verbs()[1].items():
        assert p.description and len(p.description) > 40, f"{verb}: no --help description"
        usage = p.format_usage()
        assert not re.search(r"\b([A-Z_]+) \1\b", usage), (verb, usage)


def test_the_example_system_is_the_exported_closed_loop(tmp_path, built_fmus):
    """examples/closed_loop.ssd is what ``run --export-ssp`` writes for the README's loop;
    it passes simulate's pre-flight with the built FMUs."""
    import zipfile

    ssp = tmp_path / "loop.ssp"
    env_cmd = [sys.executable, "-m", "orchestrator.cli"]
    proc = subprocess.run([*env_cmd, "run", "--scenario", "scenario1", "--controller", "VIC+IFC",
                           "--fmu", f"plant={built_fmus['plant']}",
                           "--fmu", f"controller={built_fmus['controller']}",
                           "--export-ssp", str(ssp)], capture_output=True, text=True,
                          timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    with zipfile.ZipFile(ssp) as zf:
        exported = zf.read("SystemStructure.ssd").decode()
    assert (ROOT / "examples" / "closed_loop.ssd").read_text() == exported
    proc = subprocess.run([*env_cmd, "simulate", "examples/closed_loop.ssd", "--check",
                           "--fmu", f"plant={built_fmus['plant']}",
                           "--fmu", f"controller={built_fmus['controller']}"],
                          capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr
