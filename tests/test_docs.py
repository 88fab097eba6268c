"""The manual and the README: the manual builds with warnings as errors, every shell
command that the README or a manual page shows is run by some test, and every command
of the README's table answers ``--help`` with the options the table names.
"""

from __future__ import annotations

import ast
import importlib.util
import itertools
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from terminal import redirected

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
MANUAL = ROOT / "docs"
PAGES = [README, *sorted(MANUAL.glob("*.md"))]

#: The code blocks whose lines are shell commands.
SHELLS = ("sh", "bash", "console", "shell")
_FENCE = re.compile(r"^(?P<indent>[ \t]*)```(?P<lang>[\w-]*)[^\n]*\n(?P<body>.*?)^(?P=indent)```",
                    re.S | re.M)

#: The same flags as .ci/run's build of the manual, into a folder of the test's own.
SPHINX = [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-n", "-b", "html"]


def shell_commands(text: str) -> list[str]:
    """Every command of ``text``'s shell code blocks, one a line: a console prompt
    (``$ ``) and a trailing comment dropped, continued lines joined, each part of an
    ``&&`` chain a command of its own."""
    commands = []
    for block in _FENCE.finditer(text):
        if block.group("lang") not in SHELLS:
            continue
        body = re.sub(r"\s*\\\n\s*", " ", block.group("body"))
        for line in body.splitlines():
            line = line.strip().removeprefix("$ ")
            line = re.sub(r"\s+#.*$", "", line).strip()
            if line and not line.startswith("#"):
                commands += [part.strip() for part in line.split("&&")]
    return commands


@dataclass(frozen=True)
class Runner:
    """Where a documented command is run: a test (``tests/FILE.py::NAME``, a test or a
    fixture) or CI's script (``.ci/run``), how, and what in that file shows it (each
    string must occur there)."""

    where: str
    how: str  #: "as written", "with other arguments", "started", or what stands for it
    evidence: tuple[str, ...]


#: The test that runs ``wheelset sweep`` on a small study, serially and on a cluster.
SWEEP_CLI = "tests/test_sweep.py::test_cli_runs_a_study_and_writes_table_plots_and_sensitivities"
CLUSTER = "a running LocalCluster stands for the scheduler and its workers"

#: Documented command (a prefix of it) -> who runs it.  The longest matching prefix
#: counts.  A command shown in the README or the manual with no entry fails the test.
RUNS = {
    "python3 -m pip install": Runner(".ci/run", "as written, with the test and docs extras "
                                     "(the test extra holds sweep, cosim and docs)",
                                     ('python3 -m pip install ".[test]"',
                                      'python3 -m pip install ".[docs]"')),
    "python3 -m pytest": Runner(".ci/run", "as written", ("python3 -m pytest",)),
    "python3 build_fmu.py": Runner("tests/fmu_helpers.py::fresh_clone_builds",
                                   "on the default model, with --supports free",
                                   ('"build_fmu.py", str(DEFAULT_MODEL)',)),
    "python3 build_fmu.py --fmi 3": Runner("tests/native_helpers.py::_fmi3_build",
                                           "on the default model, into a folder of the "
                                           "session's", ('"--fmi", "3"',)),
    "python3 -m sphinx -W --keep-going -n -b html docs build/docs": Runner(
        "tests/test_docs.py::test_the_manual_builds_with_warnings_as_errors",
        "as written, into a folder of the test's", ('"-W", "--keep-going", "-n", "-b", "html"',)),
    "cc -std=c99 -O2 -shared -fPIC": Runner(
        "tests/test_native_fmu.py::test_the_shipped_sources_compile_without_a_warning",
        "on the FMU's sources/, with warnings on", ('"-shared", "-fPIC"',)),
    "wheelset system run": Runner("tests/test_system_command.py::"
                                  "test_the_fmpy_master_needs_no_libcosimpy",
                                  "with --master fmpy (the libcosim master through the "
                                  "library: tests/test_closed_loop.py)", ('"system", "run"',)),
    "wheelset system study": Runner("tests/test_cli.py::test_progress_on_a_terminal",
                                    "started (its parts through the library: "
                                    "tests/test_closed_loop.py)", ('"system", "study"',)),
    "wheelset sweep studies/wear.toml": Runner(
        "tests/test_sweep.py::test_two_worker_cluster_equals_the_serial_run_exactly",
        "a two-worker local cluster on a study of a coarse mesh", ("LocalCluster",)),
    "wheelset sweep studies/wear.toml --workers 0": Runner(
        SWEEP_CLI, "on a study of a coarse mesh", ('"--workers", "0"',)),
    "wheelset sweep studies/wear.toml --scheduler": Runner(
        SWEEP_CLI, "on a running cluster given by its address", ('"--scheduler"',)),
    "dask scheduler": Runner(SWEEP_CLI, CLUSTER, ("LocalCluster(n_workers=1",)),
    "dask worker": Runner(SWEEP_CLI, CLUSTER, ("LocalCluster(n_workers=1",)),
}


def runner_of(command: str) -> Runner | None:
    """The entry of the longest prefix of ``command`` (word by word)."""
    words = command.split()
    matches = [p for p in RUNS if words[:len(p.split())] == p.split()]
    return RUNS[max(matches, key=len)] if matches else None


def documented_commands() -> list[tuple[str, str]]:
    """``(page, command)`` for every shell command of the README and the manual."""
    return [(page.relative_to(ROOT).as_posix(), command) for page in PAGES
            for command in shell_commands(page.read_text(encoding="utf-8"))]


def test_the_pages_show_shell_commands():
    """The extraction finds the README's quick start, exactly as written."""
    found = [c for page, c in documented_commands() if page == "README.md"]
    assert found[:4] == ["python3 -m pip install .", "python3 build_fmu.py",
                         'python3 -m pip install ".[test]"', "python3 -m pytest"]


@pytest.mark.parametrize("text, commands", [
    ("```sh\na --x 1   # why\n# a comment\n\nb && c\n```\n", ["a --x 1", "b", "c"]),
    ("```console\n$ a \\\n    --long\n```\n", ["a --long"]),
    ("```python\nimport a\n```\n```toml\nx = 1\n```\n", []),
    ("- item\n\n  ```bash\n  a\n  ```\n", ["a"]),
], ids=["comments-and-chains", "prompt-and-continuation", "not-shell", "indented"])
def test_shell_commands_are_read_from_every_kind_of_shell_block(text, commands):
    assert shell_commands(text) == commands


def test_every_documented_command_is_run_by_a_test():
    missing = sorted({f"{page}: {command}" for page, command in documented_commands()
                      if runner_of(command) is None})
    assert not missing, ("shell commands that no test runs (add the test, and its entry "
                         "to RUNS):\n  " + "\n  ".join(missing))


@pytest.mark.parametrize("prefix", RUNS)
def test_each_runner_exists_and_runs_its_command(prefix):
    """The registry cannot go stale: the named test or fixture is defined in its file,
    and the file holds what shows it runs the command."""
    runner = RUNS[prefix]
    path, _, name = runner.where.partition("::")
    source = (ROOT / path).read_text(encoding="utf-8")
    if name:
        defined = {n.name for n in ast.walk(ast.parse(source))
                   if isinstance(n, ast.FunctionDef)}
        assert name in defined, f"{runner.where}: no such test or fixture"
    for evidence in runner.evidence:
        assert evidence in source, f"{runner.where}: {evidence!r} not found"


# --------------------------------------------------------------------------- the table


def table_commands() -> list[tuple[list[str], list[str]]]:
    """The commands of the README's table: ``(argv, options)`` per command, the
    alternatives of a ``build|run|study`` subcommand each a command of its own."""
    text = README.read_text(encoding="utf-8")
    table = text.split("<!-- commands -->", 1)[1].split("<!-- /commands -->", 1)[0]
    found = []
    for row in table.splitlines():
        cell = re.match(r"\| `([^`]+)` \|", row)
        if not cell:
            continue
        usage = cell.group(1).replace("\\|", "|")
        words = usage.split()
        program = words[:2] if words[0] == "python3" else words[:1]
        sub = []
        for word in words[len(program):]:  # subcommands: lower-case words, "a|b" choices
            if not re.fullmatch(r"[a-z][a-z_|-]*", word):
                break
            sub.append(word.split("|"))
        options = re.findall(r"(?<![\w-])(--?[a-z][\w-]*)", usage)
        for choice in itertools.product(*sub):
            found.append(([program[-1], *choice], options))
    return found


def test_the_table_lists_every_command():
    names = {" ".join(argv) for argv, _ in table_commands()}
    assert {"build_fmu.py", "mesh", "modes", "campbell", "shapes", "paper", "reduce",
            "sweep", "system build", "system run", "system study", "hunting"} <= {
        n.removeprefix("wheelset ") for n in names}


@pytest.mark.parametrize("argv, options", table_commands(),
                         ids=[" ".join(a) for a, _ in table_commands()])
def test_every_command_of_the_table_answers_help(argv, options, tmp_path):
    """``--help`` exits 0 with the command's usage, and knows every option the table
    gives for it."""
    argv = argv[1:] if argv[0] == "wheelset" else argv
    done = redirected([*argv, "--help"], tmp_path, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("usage:"), done.stdout[:200]
    unknown = [o for o in options if o not in done.stdout]
    assert not unknown, f"{' '.join(argv)} --help does not know {unknown}"


# --------------------------------------------------------------------------- the build


@pytest.fixture(scope="module")
def sphinx():
    """Skip naming sphinx and myst-parser when the docs extra is not installed (the test
    extra brings it, so .ci/run never skips here)."""
    for module in ("sphinx", "myst_parser"):
        if importlib.util.find_spec(module) is None:
            pytest.skip(f"{module} is not installed: python3 -m pip install '.[docs]'")


def build(source: Path, out: Path) -> subprocess.CompletedProcess:
    return subprocess.run([*SPHINX, "-q", "-d", str(out / "doctrees"), str(source),
                           str(out / "html")], capture_output=True, text=True, cwd=ROOT,
                          timeout=600, stdin=subprocess.DEVNULL)


def test_the_manual_builds_with_warnings_as_errors(sphinx, tmp_path):
    # A page generated for a module since moved (an older checkout's) must not outlive it.
    stale = MANUAL / "api" / "wheelset.moved_away.rst"
    stale.parent.mkdir(exist_ok=True)
    stale.write_text("wheelset.moved\\_away\n=====================\n\n"
                     ".. automodule:: wheelset.moved_away\n")
    done = build(MANUAL, tmp_path)
    assert done.returncode == 0, done.stderr
    assert not stale.exists()
    html = tmp_path / "html"
    for page in ("index", "fmu", "physics", "api", "api/wheelset"):
        assert (html / f"{page}.html").is_file(), page
    # The API reference follows the package tree: a page for every module of it.
    modules = set(_module_files())
    pages = {p.stem for p in (html / "api").glob("wheelset*.html")}
    assert modules <= pages, sorted(modules - pages)
    # The README's command table reaches the manual through its markers.
    assert "Campbell diagram (PNG)" in (html / "commands.html").read_text(encoding="utf-8")


# --------------------------------------------------------------------------- the picture


def png_size(path: Path) -> tuple[int, int]:
    """A PNG's width and height [pixels], from its header."""
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR", f"{path}: not a PNG"
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def test_the_readme_picture_is_drawn_by_its_script(tmp_path):
    """scripts/docs_images.py draws the README's Campbell diagram again, the size of the
    checked-in one (its bytes follow the matplotlib release, so they are not compared),
    and the README shows that file."""
    done = subprocess.run([sys.executable, str(ROOT / "scripts" / "docs_images.py"),
                           "--output", str(tmp_path)], capture_output=True, text=True,
                          timeout=300, stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stderr
    checked_in = MANUAL / "images" / "campbell.png"
    assert png_size(tmp_path / "campbell.png") == png_size(checked_in)
    assert "](docs/images/campbell.png)" in README.read_text(encoding="utf-8")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["campbell.png"]  # no scratch left


# --------------------------------------------------------------------------- examples

def _module_files() -> dict[str, Path]:
    """``{module name: source file}`` of the package; the ``__main__`` modules are the
    ``python -m`` entry points, no API of their own."""
    files = {}
    for path in (ROOT / "src" / "wheelset").rglob("*.py"):
        name = path.relative_to(ROOT / "src").with_suffix("").as_posix().replace("/", ".")
        if not name.endswith("__main__"):
            files[name.removesuffix(".__init__")] = path
    return files


EXAMPLES = sorted(n for n, p in _module_files().items()
                  if ">>>" in p.read_text(encoding="utf-8"))


@pytest.mark.parametrize("name", EXAMPLES)
def test_the_docstring_examples_give_what_they_show(name):
    """Every ``>>>`` example in the package's docstrings, run as written: a figure an
    example shows is the library's output, checked like any other (so an example shows
    a float rounded to the digits that hold on every numpy, scipy and BLAS the project
    admits, not its last bits)."""
    import doctest
    import importlib

    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0, f"{name}: no example found"
    assert result.failed == 0, f"{name}: {result.failed} of {result.attempted} failed"
