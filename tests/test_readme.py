"""The figures of the README and the manual are computed by
``scripts/readme_figures.py``, never typed.

The script defines every computed figure of the README and the manual's pages with its
tolerance, and its ``--check`` recomputes them all (CI runs it: a few minutes).  Here,
in seconds: the markers of every page parse and, over all pages, name exactly the
script's figures; the quick figures (the paper's tables, the Campbell figures, the
manual's contents in the README) are what the library gives; and the check can fail: a
printed figure off its tolerance is reported, and so is a model file changed without
regenerating the pages.
"""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Groups of the script that take seconds, checked here; the others in CI.
QUICK = ("paper", "campbell", "manual")


def _load():
    """The figure script as a module."""
    spec = importlib.util.spec_from_file_location("readme_figures",
                                                  ROOT / "scripts" / "readme_figures.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["readme_figures"] = module
    spec.loader.exec_module(module)
    return module


figures = _load()


@pytest.fixture(scope="module")
def pages():
    """Every marked page: name -> (path, text, spans)."""
    return figures.read_pages(figures.Sources())


def test_the_marked_pages_are_the_readme_and_the_manual(pages):
    assert "README.md" in pages and "docs/fmu.md" in pages
    assert set(pages) == {"README.md", *(f"docs/{p.name}" for p in (ROOT / "docs").glob("*.md"))}


def test_markers_name_exactly_the_scripts_figures(pages):
    spans = {name: spans for name, (_, _, spans) in pages.items()}
    assert figures.check_markers(spans) == []
    assert len({s.name for found in spans.values() for s in found}) == len(figures.FIGURES)
    assert {f.group for f in figures.FIGURES.values()} == set(figures.GROUPS)


def _differences(pages, computed):
    return [(name, d) for name, (_, text, spans) in pages.items()
            for d in figures.compare(text, computed, spans)]


def test_quick_figures_are_what_the_library_gives(pages):
    found = figures.compute(QUICK, progress=False)
    assert found.failures == {}
    computed = found.texts
    assert {f.name for f in figures.FIGURES.values() if f.group in QUICK} == set(computed)
    differences = _differences(pages, computed)
    assert not differences, "\n".join(d.message(name) for name, d in differences)


def test_a_changed_model_default_fails_the_check(pages, tmp_path):
    """Softer bearings in the model file without regenerated pages: the paper's tables
    and the shear figures no longer match, each named with its page."""
    model = tmp_path / "ru1sh_wheelset.toml"
    source = (ROOT / "models" / "ru1sh_wheelset.toml").read_text()
    assert source.count("radial_stiffness = 6e12") == 2
    model.write_text(source.replace("radial_stiffness = 6e12", "radial_stiffness = 6e8"))
    computed = figures.compute(["paper"], figures.Sources(model=model), progress=False).texts
    failed = {(name, d.span.name) for name, d in _differences(pages, computed)}
    assert {("docs/modes.md", "paper-tables"), ("docs/model-file.md", "shear-pairs")} <= failed, \
        failed


def test_the_manual_contents_follow_its_table_of_contents(tmp_path):
    """The README's list of the manual's pages is rendered from docs/index.md's toctree
    and each page's title: a page added there appears in the list."""
    manual = tmp_path / "docs"
    manual.mkdir()
    (manual / "index.md").write_text("# Manual\n\n```{toctree}\n:maxdepth: 2\n\nfirst\n"
                                     "second\n```\n")
    (manual / "first.md").write_text("# The first page\n")
    (manual / "second.md").write_text("text\n\n# Second\n\n## not this\n")
    rendered = figures.FIGURES["manual-contents"].render(
        figures.GROUPS["manual"].compute(figures.Sources(readme=tmp_path / "README.md",
                                                         manual=manual)))
    assert rendered == "- [The first page](docs/first.md)\n- [Second](docs/second.md)"


_TABLE = figures.Table("-", columns=((1, figures.Magnitude("-", factor=30)),))
_ROUND_OFF = figures.Magnitude("-", factor=10, target=1e-8)


@pytest.mark.parametrize("check, printed, computed, ok", [
    (figures.Exact("-"), "52.45 / 158.98", "52.45 / 158.98", True),
    (figures.Exact("-"), "52.45 / 158.98", "52.45 / 158.97", False),
    (_ROUND_OFF, "4e-10", "4.1e-11", True),
    (_ROUND_OFF, "4e-10", "3e-11", False),
    (_ROUND_OFF, "4e-10", "2e-8", False),
    (_ROUND_OFF, "worst 4e-10", "best 4e-10", False),
    (figures.Magnitude("-", factor=math.inf, target=1e-5), "+3.1e-06", "-7.5e-06", True),
    (figures.Bound("-", factor=3), "0.004", "0.0035", True),
    (figures.Bound("-", factor=3), "0.003", "0.0035", False),
    (figures.Bound("-", factor=3), "0.02", "0.0035", False),
    (figures.Bound("-", factor=math.inf), "1e-7", "1.5e-8", True),
    (figures.Magnitude("-", factor=30, floor=1e-8), "9e-11", "4e-9", True),
    (figures.Magnitude("-", factor=30, floor=1e-8), "9e-11", "4e-8", False),
    (figures.Relative("-", rel=0.05), "-2.4e-5", "-2.45e-5", True),
    (figures.Relative("-", rel=0.05), "+2.4e-5", "-2.4e-5", False),
    (figures.Within("-", slack=(0, 4)), "5 + 24", "5 + 28", True),
    (figures.Within("-", slack=(0, 4)), "5 + 23", "5 + 28", False),
    (figures.Within("-", slack=(0, 4)), "6 + 28", "5 + 28", False),
    (_TABLE, "| a | b |\n|---|---|\n| 1 | 2e-9 |", "| a | b |\n|---|---|\n| 1 | 5e-8 |", True),
    (_TABLE, "| a | b |\n|---|---|\n| 1 | 2e-9 |", "| a | b |\n|---|---|\n| 2 | 2e-9 |", False),
    (_TABLE, "| a |\n|---|\n| 1 |", "| a |\n|---|\n| 1 |\n| 2 |", False),
], ids=["exact", "exact-differs", "magnitude", "magnitude-factor", "magnitude-target",
        "magnitude-text", "below-target-any-sign", "below-floor", "above-floor", "relative",
        "relative-sign", "bound", "bound-too-low",
        "bound-too-loose", "bound-any", "within", "within-too-far", "within-exact-entry",
        "table-column", "table-exact-cell", "table-rows"])
def test_tolerances(check, printed, computed, ok):
    assert (check.differs(printed, computed) is None) == ok


@pytest.mark.parametrize("text, message", [
    ("a <!-- figure: x -->1", "figure 'x' is never closed"),
    ("<!-- figure: x --><!-- figure: y -->1<!-- /figure -->", "opens inside figure 'x'"),
    ("a\nb <!-- /figure -->", "2: a closing marker without its figure"),
], ids=["unclosed", "nested", "stray"])
def test_broken_markers(text, message):
    with pytest.raises(figures.ReadmeError, match=message):
        figures.parse(text)


def test_unknown_and_missing_figures_are_named():
    spans = figures.parse("x <!-- figure: no-such-figure -->1<!-- /figure -->", "docs/a.md")
    problems = figures.check_markers({"README.md": (), "docs/a.md": spans})
    assert problems[0] == "docs/a.md:1: unknown figure 'no-such-figure'"
    assert problems[1] == (f"figure {next(iter(figures.FIGURES))!r} has no marker in "
                           "README.md, docs/a.md")
    assert len(problems) == 1 + len(figures.FIGURES)


def test_a_figure_in_any_page_counts_and_may_stand_in_several():
    names = list(figures.FIGURES)
    half = len(names) // 2

    def marks(some):
        return "".join(f"<!-- figure: {name} -->x<!-- /figure -->" for name in some)

    assert figures.check_markers({"README.md": figures.parse(marks(names[:half])),
                                  "docs/a.md": figures.parse(marks(names[half - 1:]))}) == []


def test_rewrite_keeps_figures_within_tolerance_and_indents_blocks():
    text = ("a <!-- figure: reduction-static-error -->3.7e-10<!-- /figure --> b "
            "<!-- figure: campbell-backward -->269.4<!-- /figure -->\n"
            "- item\n  <!-- figure: system-accuracy-table -->\n  | old |\n"
            "  <!-- /figure -->\n")
    computed = {"reduction-static-error": "4e-10", "campbell-backward": "269.3",
                "system-accuracy-table": "| h |\n|---|\n| 1 |"}
    new, done = figures.rewrite(text, computed, figures.parse(text))
    assert done == ["campbell-backward", "system-accuracy-table"]
    assert new == ("a <!-- figure: reduction-static-error -->3.7e-10<!-- /figure --> b "
                   "<!-- figure: campbell-backward -->269.3<!-- /figure -->\n"
                   "- item\n  <!-- figure: system-accuracy-table -->\n  | h |\n  |---|\n"
                   "  | 1 |\n  <!-- /figure -->\n")
    assert figures.compare(new, computed, figures.parse(new)) == []
