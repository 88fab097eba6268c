"""Sphinx configuration of the wheelset manual (MyST pages, API from the docstrings).

Build it with ``python3 -m sphinx -W --keep-going -n -b html docs build/docs``.
"""

from __future__ import annotations

import importlib
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# Document the source tree beside this file, not whichever wheelset is installed.
sys.path.insert(0, str(ROOT / "src"))

import sphinx.ext.autosummary  # noqa: E402
from sphinx.ext.autosummary import _import_by_name  # noqa: E402

import wheelset  # noqa: E402

# The API pages are generated (autosummary, into api/, which git ignores): generated
# afresh on every build, so that a page of a module since moved or removed cannot
# outlive it and break the build.
shutil.rmtree(ROOT / "docs" / "api", ignore_errors=True)

project = "wheelset"
author = "the wheelset developers"
copyright = "the wheelset developers"
release = version = wheelset.__version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build"]
templates_path = ["_templates"]

myst_heading_anchors = 3
autosummary_generate = True
# Each object once, on the page of the module that defines it: a package's re-exports
# (its ``__all__``) are not documented again, so that no object has two descriptions.
autodoc_default_options = {"members": True, "undoc-members": True,
                           "ignore-module-all": True, "show-inheritance": True}
autosummary_ignore_module_all = True
autosummary_imported_members = False
napoleon_numpy_docstring = True
napoleon_google_docstring = False
nitpicky = True
html_theme = "alabaster"
# numpydoc type specs ("ndarray of complex, shape (n_dof, k)") are read as text, not
# as cross-references: their shapes and units are not Python objects.
napoleon_use_param = False
napoleon_use_rtype = False
napoleon_custom_sections = [("Attributes", "params_style")]

# No internet, so no intersphinx: the external types that signatures and docstrings name
# have no target here.  Each is ignored by name; any other unresolved reference (this
# package's own objects, above all) fails the build.
nitpick_ignore = [
    ("py:class", "numpy.ndarray"),  # numpy's array, in most signatures
    ("py:class", "ndarray"),  # the same, as numpydoc docstrings name it
    ("py:class", "pathlib.Path"),  # the standard library's paths
    ("py:class", "argparse.Namespace"),  # the command line's parsed arguments
    ("py:class", "argparse.ArgumentParser"),  # the command line's parsers
    ("py:class", "ast.Expression"),  # a study file's parsed expressions
    ("py:class", "xml.etree.ElementTree.Element"),  # the model description's XML
    ("py:class", "tqdm.tqdm"),  # the progress bars
    ("py:class", "tqdm.std.tqdm"),  # the same, by its defining module
    ("py:class", "pyarrow.Table"),  # a design study's stored rows
    ("py:func", "dataclasses.dataclass"),  # the standard library's decorator
]
nitpick_ignore_regex = [
    (r"py:class", r"scipy\.sparse\._cs[rc]\.cs[rc]_matrix"),  # scipy's sparse matrices
]

_ATTRIBUTE_DOCS: dict[str, list[str]] = {}


def _keep_attribute_doc(app, what, name, obj, options, lines):
    """Before napoleon: remember an attribute's or constant's doc comment."""
    if what in ("attribute", "data", "property"):
        _ATTRIBUTE_DOCS[name] = list(lines)


def _restore_attribute_doc(app, what, name, obj, options, lines):
    """After napoleon: put the doc comment back as written.  The comments are plain
    text (``#: [N/m], track z; nan: radial``), which napoleon would otherwise split at
    their first colon into a type and a description."""
    if what in ("attribute", "data", "property") and name in _ATTRIBUTE_DOCS:
        lines[:] = _ATTRIBUTE_DOCS.pop(name)


def _modules_first(name: str, grouped_exception: bool = True):
    """autosummary's import, a module before a package attribute of the same name: the
    study package's function ``evaluate`` would otherwise stand for its module
    ``evaluate`` in the recursive listing."""
    try:
        return importlib.import_module(name), None, name
    except ImportError:
        return _import_by_name(name, grouped_exception)


def setup(app):
    sphinx.ext.autosummary._import_by_name = _modules_first
    # napoleon processes docstrings at the default priority, 500.
    app.connect("autodoc-process-docstring", _keep_attribute_doc, priority=400)
    app.connect("autodoc-process-docstring", _restore_attribute_doc, priority=600)
