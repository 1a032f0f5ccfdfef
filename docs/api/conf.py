"""Sphinx configuration of the API page: ``make docs`` builds it into build/docs/api/html/.

Sphinx with numpydoc, because the docstrings are numpydoc (as numpy's, SciPy's and
python-control's are) and numpydoc is the reference parser of that format: what it renders is
what tests/core/test_docstrings.py checks, and with ``-W -n`` (warnings as errors, nitpicky)
every cross-reference in them must resolve. The build runs with no network (intersphinx
is off), so types from other libraries (numpy, pandas, matplotlib, python-control, dask) are
plain text; the project's own types are links (``numpydoc_xref_aliases``).
"""

from __future__ import annotations

from numpydoc.xref import DEFAULT_LINKS

import quadcosim

project = "quadcosim"
author = "quadcosim developers"
copyright = "quadcosim developers"  # noqa: A001 (Sphinx's name)
release = version = quadcosim.__version__

extensions = ["sphinx.ext.autodoc", "numpydoc"]
root_doc = "index"
exclude_patterns = ["_build"]
html_theme = "alabaster"
html_static_path: list[str] = []
html_theme_options = {"description": "FMI co-simulation of a quadrotor: the Python API",
                      "page_width": "1100px", "sidebar_width": "260px"}
html_sidebars = {"**": ["about.html", "localtoc.html", "relations.html", "searchbox.html"]}

# The signatures show names and defaults; the types are in each docstring's Parameters
# section (numpydoc), written once there.
autodoc_typehints = "none"
autodoc_member_order = "bysource"
autodoc_default_options = {"exclude-members": "__init__"}

# numpydoc: the members that the pages list are named there (no autosummary tables of
# every dataclass field); a type is a link only for the project's own names.
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = True
numpydoc_xref_ignore = "all"
numpydoc_xref_aliases = {
    # numpydoc's defaults point at the Python and numpy docs through intersphinx: plain
    # names here (left unresolved on purpose, see nitpick_ignore_regex)
    **{name: name for name in DEFAULT_LINKS},
    "Scenario": "quadcosim.Scenario",
    "Result": "quadcosim.Result",
    "LinearModels": "quadcosim.LinearModels",
    "UserError": "quadcosim.UserError",
    "SimulationError": "quadcosim.SimulationError",
    "quadcosim.Scenario": "quadcosim.Scenario",
    "quadcosim.analysis.report.Report": "quadcosim.analysis.report.Report",
    "quadcosim.analysis.esspc_loops.OperatingPoint":
        "quadcosim.analysis.esspc_loops.OperatingPoint",
}
# Checked while building: every parameter documented (PR01), none documented that does not
# exist (PR02), a docstring for every object on the page (GL08).
numpydoc_validation_checks = {"PR01", "PR02", "GL08"}
# The dataclasses' fields are their constructors' parameters, documented under Attributes as
# the project's rule has it (tests/core/test_docstrings.py); Report.html's one flag is in its
# summary line (that rule asks for a Parameters section from two parameters on).
numpydoc_validation_exclude = {r"^quadcosim\.(Result|LinearModels)$",
                               r"^quadcosim\.analysis\.report\.Report$",
                               r"^quadcosim\.analysis\.report\.Report\.html$",
                               r"^quadcosim\.analysis\.esspc_loops\.OperatingPoint$"}

# Nitpicky: a reference that resolves nowhere is an error, except to the standard library and
# the libraries above (no intersphinx without a network).
nitpicky = True
# A type in a numpydoc type field that is not the project's stays plain text (its name
# does not start with quadcosim); references written with a role (:func:, :meth:, :mod:, …)
# must resolve, but for the internals below that the documented objects' docstrings mention.
nitpick_ignore_regex = [(r"py:(class|data|obj)", r"(?!quadcosim\b).*")]
nitpick_ignore = [
    ("py:class", "quadcosim.analysis.margins.Value"),
    ("py:func", "quadcosim.analysis.margins.json_ready"),
    ("py:func", "render_html"),
    ("py:class", "quadcosim.orchestrator.structure.Scenario"),
]


def _hide_signature(app, what, name, obj, options, signature, return_annotation):
    """Result and LinearModels are returned, not made by a user: no constructor signature."""
    if what == "class" and name in ("quadcosim.Result", "quadcosim.LinearModels"):
        return "", None
    return None


def setup(app):
    app.connect("autodoc-process-signature", _hide_signature)
