"""The import rules of docs/architecture.md, checked on every module's source (ast).

Every import statement counts, also those inside functions, so a lazy import
cannot slip past a rule.
"""

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("orchestrator", "controller_fmu", "plant_fmu")
STDLIB = set(sys.stdlib_module_names)


def _module_name(path):
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    is_package = parts[-1] == "__init__"
    return ".".join(parts[:-1] if is_package else parts), is_package


def imports_of(source, name, is_package=False):
    """Every module that ``source`` (module ``name``) imports, as absolute dotted names."""
    package = name.split(".") if is_package else name.split(".")[:-1]
    out = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            out.add(target)
            # `from pkg import module` imports the module too
            out.update(f"{target}.{alias.name}" for alias in node.names)
    return out


def _modules(*globs):
    return sorted({p for g in globs for p in ROOT.glob(g) if "__pycache__" not in p.parts})


def _allowed(target, allowed):
    # a parent package of an allowed module is allowed too (`from .. import x` imports it)
    return (target.split(".")[0] in STDLIB
            or any(target == a or target.startswith(a + ".") or a.startswith(target + ".")
                   for a in allowed))


def _violations(paths, allowed):
    bad = []
    for path in paths:
        found = imports_of(path.read_text(), *_module_name(path))
        bad.extend(f"{path.relative_to(ROOT)} imports {target}"
                   for target in sorted(found) if not _allowed(target, allowed))
    return bad


def test_every_package_module_is_under_a_rule():
    ruled = set(_modules("orchestrator/engine/**/*.py", "orchestrator/fmukit/**/*.py",
                         "orchestrator/study/**/*.py", "orchestrator/commands/**/*.py",
                         "controller_fmu/**/*.py", "plant_fmu/**/*.py"))
    loose = {ROOT / "orchestrator" / "__init__.py", ROOT / "orchestrator" / "cli.py"}
    assert set(_modules("orchestrator/**/*.py", "controller_fmu/**/*.py",
                        "plant_fmu/**/*.py")) == ruled | loose


def test_the_engine_imports_no_study_no_kit_no_core():
    # tqdm: the progress bar of orchestrator/engine/progress.py, which every layer uses
    third_party = ("numpy", "pandas", "fmpy", "defusedxml", "lxml", "pyarrow", "xmlschema",
                   "tqdm")
    bad = _violations(_modules("orchestrator/engine/**/*.py"),
                      ("orchestrator.engine", *third_party))
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("core", ["controller_fmu/core", "plant_fmu/core"])
def test_the_cores_import_only_the_standard_library_and_themselves(core):
    package = core.replace("/", ".")
    bad = _violations(_modules(f"{core}/**/*.py"), (package,))
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("slave, core", [("controller_fmu/slave.py", "controller_fmu.core"),
                                         ("plant_fmu/slave.py", "plant_fmu.core"),
                                         ("controller_fmu/planar_slave.py", "controller_fmu.core"),
                                         ("plant_fmu/planar_slave.py", "plant_fmu.core")])
def test_the_slaves_import_only_their_core_and_the_shell(slave, core):
    stem = "phri_haptic_controller" if "controller" in slave else "phri_table_plant"
    stem += "2d" if "planar" in slave else ""
    allowed = (core, "orchestrator.fmukit.shell", "pythonfmu",
               f"{stem}_core", f"{stem}_shell")  # the names inside the FMU
    bad = _violations([ROOT / slave], allowed)
    assert not bad, "\n".join(bad)


def test_the_shell_ships_alone():
    """The shell is copied into every FMU: only the standard library, pythonfmu and the
    engine's unit parser (itself standard library only, copied beside the shell)."""
    bad = _violations([ROOT / "orchestrator" / "fmukit" / "shell.py"],
                      ("pythonfmu", "orchestrator.engine.units"))
    assert not bad, "\n".join(bad)
    bad = _violations([ROOT / "orchestrator" / "engine" / "units.py"], ())
    assert not bad, "\n".join(bad)


def test_the_kit_does_not_import_the_study():
    bad = _violations(_modules("orchestrator/fmukit/**/*.py"),
                      ("orchestrator.fmukit", "orchestrator.engine", "controller_fmu",
                       "plant_fmu", "pythonfmu", "fmpy", "numpy"))
    assert not bad, "\n".join(bad)


def test_the_study_does_not_import_the_kit():
    """The study runs FMUs through the engine; only ``phri-cosim build`` (the CLI) builds."""
    allowed = ("orchestrator.study", "orchestrator.engine", "controller_fmu", "plant_fmu",
               "numpy", "pandas", "matplotlib", "tqdm", "distributed", "dask", "pyarrow",
               "scipy", "optuna", "fmpy", "PIL")
    bad = _violations(_modules("orchestrator/study/**/*.py"), allowed)
    assert not bad, "\n".join(bad)


def test_the_commands_import_only_the_wings():
    """A verb parses its flags and calls the library: the engine, the kit, the study."""
    allowed = ("orchestrator.commands", "orchestrator.engine", "orchestrator.fmukit",
               "orchestrator.study")
    bad = _violations(_modules("orchestrator/commands/**/*.py"), allowed)
    assert not bad, "\n".join(bad)


def test_only_the_command_line_imports_argparse():
    """The library knows nothing of flags: argparse belongs to ``orchestrator/commands/`` and
    ``orchestrator/cli.py``, so a verb's flags live in one file."""
    cli = {ROOT / "orchestrator" / "cli.py", *_modules("orchestrator/commands/**/*.py")}
    bad = [f"{path.relative_to(ROOT)} imports argparse"
           for path in _modules("orchestrator/**/*.py", "controller_fmu/**/*.py",
                                "plant_fmu/**/*.py")
           if path not in cli and "argparse" in imports_of(path.read_text(),
                                                           *_module_name(path))]
    assert not bad, "\n".join(bad)


def test_every_verb_is_one_module_of_the_commands():
    """``phri-cosim VERB`` runs ``orchestrator.commands.VERB.main``; every module there but
    the shared flags is a verb."""
    import argparse

    from orchestrator.cli import make_parser

    sub = next(a for a in make_parser()._actions if isinstance(a, argparse._SubParsersAction))
    for verb, parser in sub.choices.items():
        handler = parser.get_default("handler")
        assert (handler.__module__, handler.__name__) == (f"orchestrator.commands.{verb}",
                                                          "main"), verb
    modules = {p.stem for p in (ROOT / "orchestrator" / "commands").glob("*.py")}
    assert modules - {"__init__", "flags"} == set(sub.choices)


def test_the_checker_sees_lazy_relative_and_aliased_imports():
    source = ("import numpy as np\nfrom . import ssp\n"
              "def f():\n    from ..study.api import run\n    import plant_fmu.core\n")
    found = imports_of(source, "orchestrator.engine.master")
    assert {"numpy", "orchestrator.engine.ssp", "orchestrator.study.api",
            "plant_fmu.core"} <= found
    allowed = ("orchestrator.engine", "numpy")
    assert sorted(t for t in found if not _allowed(t, allowed)) == [
        "orchestrator.study.api", "orchestrator.study.api.run", "plant_fmu.core"]


def test_the_repository_stands_alone():
    """Code, docs and tests cite the thesis and our docs/, never notes a clone lacks."""
    import re
    import subprocess

    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.split()
    pattern = re.compile(r"DESIGN\.md|\.\./shared|\bissue [0-9]+")
    bad = [f"{name}:{n}" for name in files if name.endswith((".py", ".md", ".c", ".h", ".toml"))
           and name != "tests/test_architecture.py"
           for n, line in enumerate((ROOT / name).read_text(errors="replace").splitlines(), 1)
           if pattern.search(line)]
    assert not bad, bad


# -- no import circles, the study kinds -------------------------------------------------

def _imported_modules(source, name, is_package, modules):
    """The modules among ``modules`` that ``source`` imports: ``from pkg import sub`` counts
    as an import of the submodule only (its package is being imported already), and
    ``pkg.module.name`` as one of ``pkg.module`` (the longest prefix that is a module)."""
    package = name.split(".") if is_package else name.split(".")[:-1]

    def module_of(target):
        parts = target.split(".")
        return next((".".join(parts[:k]) for k in range(len(parts), 0, -1)
                     if ".".join(parts[:k]) in modules), None)

    out = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out.update(module_of(alias.name) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                out.add(sub if sub in modules else module_of(target))
    out.discard(None)
    out.discard(name)
    return out


def import_graph(paths):
    """{module: {modules it imports}} among the modules at ``paths``."""
    names = {}
    for path in paths:
        name, is_package = _module_name(path)
        names[name] = (path, is_package)
    return {name: _imported_modules(path.read_text(), name, is_package, names)
            for name, (path, is_package) in names.items()}


def circles(graph):
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_circle_finder_finds_a_circle_and_only_circles():
    assert circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert circles({"a": {"b"}, "b": set(), "c": {"b"}}) == []
    modules = {"p", "p.a", "p.b"}
    assert _imported_modules("from . import a\nfrom .b import f\n", "p.c", False,
                             modules) == {"p.a", "p.b"}
    assert _imported_modules("from . import helper\n", "p.c", False, modules) == {"p"}


def test_no_import_circles_between_the_files_of_the_packages():
    graph = import_graph(_modules("orchestrator/**/*.py", "controller_fmu/**/*.py",
                                  "plant_fmu/**/*.py", "benchmarks/**/*.py"))
    found = circles(graph)
    assert not found, "import circles: " + "; ".join(" <-> ".join(c) for c in found)


def _kind_files():
    """The registry and each kind's own files (what may name a kind)."""
    from orchestrator.study import kinds

    own = {ROOT / "orchestrator" / "study" / "kinds.py"}
    for module in kinds.KINDS.values():
        path = ROOT / Path(*module.split("."))
        package = path.parent if path.name == "kind" else path
        own |= set(_modules(f"{package.relative_to(ROOT)}/**/*.py")) if package.is_dir() \
            else set()
        own.add(path.with_suffix(".py"))
    return own


def _names_a_kind(source, kind_names):
    """The string constants of ``source`` (docstrings aside) that name a study kind or a
    kind's runner (``planar-fmu``)."""
    tree = ast.parse(source)
    docstrings = {id(node.body[0].value) for node in ast.walk(tree)
                  if isinstance(node, (ast.Module, ast.FunctionDef, ast.ClassDef,
                                       ast.AsyncFunctionDef))
                  and node.body and isinstance(node.body[0], ast.Expr)
                  and isinstance(node.body[0].value, ast.Constant)}
    return [node.value for node in ast.walk(tree)
            if isinstance(node, ast.Constant) and isinstance(node.value, str)
            and id(node) not in docstrings
            and any(node.value == k or node.value.startswith(f"{k}-") for k in kind_names)]


def test_no_module_outside_a_study_kind_tests_a_kind_name():
    from orchestrator.study import kinds

    kind_names = set(kinds.KINDS)
    assert _names_a_kind('x = "planar"\nif k.startswith("planar-"): pass\n', kind_names) == [
        "planar", "planar-"]
    assert _names_a_kind('"""the planar study"""\nhelp = "with --study planar"\n',
                         kind_names) == []
    own = _kind_files()
    bad = [f"{path.relative_to(ROOT)}: {name!r}"
           for path in _modules("orchestrator/**/*.py") if path not in own
           for name in _names_a_kind(path.read_text(), kind_names)]
    assert not bad, "\n".join(bad)


def test_every_public_name_of_the_package_resolves():
    import orchestrator

    missing = [name for name in orchestrator.__all__ if getattr(orchestrator, name, None) is None]
    assert not missing, missing
