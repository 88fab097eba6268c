"""The package tree reads as the pipeline: every import runs down its stages or within
one, with no circle between modules; in the native runtime the model reaches the host
through its own interface, never through the FMI layer.

The imports are read from the source (every ``import`` and ``from ... import`` of each
module, function-local ones included), not from an interpreter's run, so an import that
only some code path reaches counts as much as one at the top of a module.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "wheelset"
RUNTIME = PACKAGE / "fmu" / "native" / "runtime"

#: The stages of the pipeline, lowest first, each with the modules it holds (a package
#: holds its submodules) and why it stands there.  A module imports from its own stage
#: or a lower one.
STAGES = (
    ("base", ("wheelset", "wheelset.exceptions", "wheelset.fileio", "wheelset.progress",
              "wheelset.threads", "wheelset.commandline"),
     "what every stage uses: exceptions, atomic files, progress, BLAS threads, "
     "command-line helpers"),
    ("fe", ("wheelset.fe",),
     "the finite-element model and its analysis: the source of everything after it"),
    ("reduction", ("wheelset.reduction",),
     "the reduced state-space model, made from the finite-element model"),
    ("fmu", ("wheelset.fmu",),
     "FMUs of the reduced model, validated against the finite-element model"),
    ("vehicle", ("wheelset.vehicle",),
     "the wheelset in a vehicle: track, contact, suspension, their FMUs and the loop"),
    ("studies", ("wheelset.studies",),
     "design studies over variants of the model, using every stage below"),
    ("plots", ("wheelset.plots",),
     "figures of the results of every stage; the library draws nothing unless asked"),
    ("cli", ("wheelset.cli",),
     "the command line, a thin layer over everything"),
)


def modules(root: Path, package: str = "wheelset") -> dict[str, tuple[Path, bool]]:
    """``{dotted name: (file, is a package)}`` of every module under ``root``."""
    found = {}
    for path in sorted(root.rglob("*.py")):
        parts = [package, *path.relative_to(root).with_suffix("").parts]
        is_package = parts[-1] == "__init__"
        found[".".join(parts[:-1] if is_package else parts)] = (path, is_package)
    return found


def imports(name: str, path: Path, is_package: bool, known: set[str]) -> set[str]:
    """The modules of ``known`` that module ``name`` imports anywhere in its source."""
    here = name if is_package else name.rpartition(".")[0]
    root = name.split(".")[0]
    targets = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            candidates = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here.split(".")[:len(here.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            # ``from package import module`` imports the module itself
            candidates = [f"{module}.{a.name}" if f"{module}.{a.name}" in known else module
                          for a in node.names]
        else:
            continue
        for candidate in candidates:
            if candidate != root and not candidate.startswith(root + "."):
                continue
            while candidate not in known:  # ``import a.b.c`` of a name inside a module
                candidate = candidate.rpartition(".")[0]
            if candidate != name:
                targets.add(candidate)
    return targets


def import_graph(root: Path, package: str = "wheelset") -> dict[str, set[str]]:
    """Each module of the package at ``root`` -> the package's modules it imports."""
    found = modules(root, package)
    return {name: imports(name, path, is_package, set(found))
            for name, (path, is_package) in found.items()}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The circles of ``graph``: one per strongly connected component of more than one
    node (or a node importing itself), each as a closed path through it."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(node):  # Tarjan's algorithm
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for target in sorted(graph.get(node, ())):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1 or node in graph.get(node, ()):
                found.append(_closed_path(graph, set(component)))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def _closed_path(graph: dict[str, set[str]], component: set[str]) -> list[str]:
    """A shortest circle through the first member of ``component`` (breadth first)."""
    start = min(component)
    previous, queue = {}, [start]
    while queue:
        node = queue.pop(0)
        for target in sorted(graph[node] & component):
            if target == start:
                path = [node]
                while path[-1] != start:
                    path.append(previous[path[-1]])
                return [*reversed(path), start]
            if target not in previous:
                previous[target] = node
                queue.append(target)
    raise AssertionError(f"no circle through {start}")


def stage_of(module: str, stages=STAGES) -> int:
    """The index in ``stages`` of the stage holding ``module``."""
    for i, (_, members, _) in enumerate(stages):
        if any(module == m or (m.count(".") > 0 and module.startswith(m + "."))
               for m in members):
            return i
    raise KeyError(module)


def upward_imports(graph: dict[str, set[str]], stages=STAGES) -> list[str]:
    """Every import of ``graph`` from a lower stage into a higher one, as a sentence."""
    names = [s[0] for s in stages]
    return [f"{module} ({names[stage_of(module, stages)]}) imports {target} "
            f"({names[stage_of(target, stages)]})"
            for module, targets in sorted(graph.items()) for target in sorted(targets)
            if stage_of(target, stages) > stage_of(module, stages)]


# --------------------------------------------------------------------------- Python

def test_every_module_belongs_to_a_stage():
    unplaced = []
    for module in import_graph(PACKAGE):
        try:
            stage_of(module)
        except KeyError:
            unplaced.append(module)
    assert not unplaced, f"modules in no stage of STAGES: {unplaced}"


def test_no_import_circle_between_modules():
    found = cycles(import_graph(PACKAGE))
    assert not found, "import circles:\n" + "\n".join(" -> ".join(c) for c in found)


def test_imports_run_down_the_pipeline():
    found = upward_imports(import_graph(PACKAGE))
    assert not found, "imports against the pipeline:\n" + "\n".join(found)


def test_the_walk_sees_every_kind_of_import():
    """The walk finds what the checks rely on, in the real package: relative and
    absolute imports, ``from package import module`` and function-local imports."""
    graph = import_graph(PACKAGE)
    assert "wheelset.fe.assembly" in graph["wheelset.fe.eigen"]  # from .assembly import
    assert "wheelset.reduction.statespace" in graph["wheelset.fmu.options"]  # from .. import m
    assert "wheelset.plots.campbell" in graph["wheelset.cli.analysis"]  # inside a function
    assert "wheelset.fmu.native.build" in graph["wheelset.fmu.native"]  # package -> module
    assert "wheelset" in graph["wheelset.fmu.native.build"]  # from ... import __version__


BAD_TREES = {
    "upward, function-local": ({
        "__init__.py": "",
        "exceptions.py": "def f():\n    from .fe import model\n",
        "fe/__init__.py": "", "fe/model.py": ""},
        "upward", "wheelset.exceptions (base) imports wheelset.fe.model (fe)"),
    "circle, relative": ({
        "__init__.py": "",
        "fe/__init__.py": "", "fe/a.py": "from . import b\n",
        "fe/b.py": "from .a import x\n"},
        "cycle", "wheelset.fe.a -> wheelset.fe.b -> wheelset.fe.a"),
    "circle, absolute, three modules": ({
        "__init__.py": "",
        "fe/__init__.py": "", "fe/a.py": "import wheelset.fe.b\n",
        "fe/b.py": "from wheelset.fe.c import y\n", "fe/c.py": "from wheelset.fe import a\n"},
        "cycle", "wheelset.fe.a -> wheelset.fe.b -> wheelset.fe.c -> wheelset.fe.a"),
}


@pytest.mark.parametrize("case", list(BAD_TREES), ids=list(BAD_TREES))
def test_the_checks_catch_a_bad_tree(tmp_path, case):
    files, kind, expected = BAD_TREES[case]
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    graph = import_graph(tmp_path)
    if kind == "upward":
        assert upward_imports(graph) == [expected]
        assert not cycles(graph)
    else:
        assert [" -> ".join(c) for c in cycles(graph)] == [expected]
        assert not upward_imports(graph)


# --------------------------------------------------------------------------- C runtime

C_KEYWORDS = {"if", "for", "while", "switch", "return", "sizeof", "defined", "else", "do"}


def _code(text: str) -> str:
    """C source without comments, string and character literals, and preprocessor
    lines (their macros are read where they are used)."""
    text = re.sub(r"/\*.*?\*/|//[^\n]*", " ", text, flags=re.S)
    text = re.sub(r'"(\\.|[^"\\])*"|\'(\\.|[^\'\\])*\'', '""', text)
    return re.sub(r"^[ \t]*#(?:[^\n]*\\\n)*[^\n]*", " ", text, flags=re.M)


def c_functions(text: str) -> tuple[set[str], set[str]]:
    """``(defined, called)``: the functions a C file defines (at file scope, with a
    body) and the names it calls inside its function bodies."""
    code = _code(text)
    defined, called, depth, start = set(), set(), 0, 0
    for i, char in enumerate(code):
        if char == "{":
            if depth == 0:
                head = code[start:i]
                match = re.search(r"(\w+)\s*\([^;{}]*\)\s*$", head)
                if match and "=" not in head:
                    defined.add(match.group(1))
                body_start = i
            depth += 1
        elif char == "}":
            depth -= 1
            if depth == 0:
                called |= set(re.findall(r"\b(\w+)\s*\(", code[body_start:i]))
                start = i + 1
        elif char == ";" and depth == 0:
            start = i + 1
    return defined, called - C_KEYWORDS


def c_graph(folder: Path) -> dict[str, set[str]]:
    """Each C file of ``folder`` -> the other C files whose functions it calls."""
    parsed = {p.name: c_functions(p.read_text(encoding="utf-8"))
              for p in sorted(folder.glob("*.c"))}
    where = {f: name for name, (defined, _) in parsed.items() for f in defined}
    return {name: {where[f] for f in called if f in where and where[f] != name}
            for name, (_, called) in parsed.items()}


def test_the_c_model_calls_nothing_of_the_fmi_layers():
    """One model under two generic layers: the model and what the layers share
    (instance.c) call neither layer; each layer reaches the model through instance.c
    and calls nothing of the other; everything reaches the host through host.c."""
    graph = c_graph(RUNTIME)
    layers = {"fmi2Functions.c", "fmi3Functions.c"}
    for shared in ("model.c", "instance.c", "stepping.c", "expm.c", "host.c"):
        assert not graph[shared] & layers, (shared, graph[shared])
    for layer in layers:
        assert {"instance.c", "model.c"} & graph[layer] and not graph[layer] & layers, graph
    assert "host.c" in graph["model.c"] and "host.c" in graph["instance.c"], graph


def test_no_call_circle_between_the_c_files():
    found = cycles(c_graph(RUNTIME))
    assert not found, "call circles:\n" + "\n".join(" -> ".join(c) for c in found)


def test_the_c_reading_sees_definitions_and_calls():
    """Against a file written for it: a definition with a body counts, a prototype
    and a macro do not; calls inside bodies count, keywords do not."""
    defined, called = c_functions(
        '#define TWICE(x) helper(x)\nstatic int helper(int x);\n'
        '/* not_a_call(1) */\nstatic int helper(int x) { return x; }\n'
        'int api(const char *s) {\n    if (s) { return helper(TWICE(2)); }\n'
        '    log_it("call(%d)", 1);\n    return 0;\n}\n')
    assert defined == {"helper", "api"}
    assert called == {"helper", "TWICE", "log_it"}


def test_every_c_file_is_compiled_and_shipped():
    """The native build compiles every C file of the runtime and ships every header."""
    from wheelset.fmu.native.build import C_HEADERS, C_SOURCES

    assert sorted(C_SOURCES) == sorted(p.name for p in RUNTIME.glob("*.c"))
    assert sorted(C_HEADERS) == sorted(p.name for p in RUNTIME.glob("*.h"))
