"""Sphinx configuration of the pvs-verify site (``make docs``: offline, warnings are errors)."""

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE / "_ext"), str(HERE.parent)]

from pvs_verify import __version__  # noqa: E402

project = "pvs-verify"
author = "pvs-verify contributors"
release = version = __version__
copyright = "pvs-verify contributors"

extensions = [
    "myst_nb",                 # Markdown pages and the executed notebooks
    "sphinx.ext.autodoc",
    "numpydoc",
    "sphinx.ext.mathjax",
    "sphinxarg.ext",           # the CLI reference, from the argparse parser
    "pvs_docs",                # the generated parts (docs/_ext/pvs_docs.py)
    "visible_maths",           # no ASCII maths in what a reader sees (docs/_ext/visible_maths.py)
]

source_suffix = {".md": "myst-nb", ".ipynb": "myst-nb"}
root_doc = "index"
exclude_patterns = ["_build", "generated/*.md"]
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence"]
myst_heading_anchors = 3
# The notebooks are executed once per CI run by tests/test_notebooks.py (or by the build where
# that execution is missing or stale, docs/_ext/notebook_store.py): never here.
nb_execution_mode = "off"
nb_merge_streams = True
# A notebook's Markdown output (a table of an experiment's setup, with its maths) is read as
# MyST, as the pages are: CommonMark, the default, has no tables and no dollar maths.
nb_render_markdown_format = "myst"

# The API reference: the face's names, their numpydoc docstrings checked for Parameters and
# Returns (numpydoc's validation; an error fails the build).
autodoc_typehints = "signature"
autodoc_member_order = "bysource"
autodoc_default_options = {"undoc-members": False}
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_validation_checks = {"PR01", "PR02", "PR03", "PR10", "RT01"}
# A record's fields (a dataclass) are documented as numpydoc Attributes, and an enum's members by
# their values: their constructors' parameters are those fields, so the check of Parameters
# applies to functions and methods, and to the classes that are neither.
numpydoc_validation_exclude = {
    r"\.(Scenario|ClosedLoop|Result|Verdict)$",
    r"\.(Variant|Dynamics|EstimatorKind|CameraModel|Mode|Integrator)$",
}
# A Python reference in a docstring to an object that exists but is not on the site (a name of
# another package, or an inner name of ours) renders as text (docs/_ext/pvs_docs.py:
# resolve_existing); a reference to nothing importable stays a warning, so an error.

html_theme = "furo"
html_title = f"pvs-verify {release}"
# MathJax from Debian's libjs-mathjax, copied into the site (docs/_ext/pvs_docs.py): no CDN.
mathjax_path = "mathjax/MathJax.js?config=TeX-AMS_SVG"
mathjax3_config = None
# MyST marks each page's section tex2jax_ignore (no "$" in the text is maths); MathJax 2 then
# typesets only the elements Sphinx writes the maths in (class "math", and a notebook's
# output_area): without processClass it typesets nothing of a page's body.
mathjax2_config = {"tex2jax": {"inlineMath": [["$", "$"], ["\\(", "\\)"]],
                               "processEscapes": True,
                               "processClass": "math|output_area|tex2jax_process|mathjax_process",
                               "ignoreClass": "tex2jax_ignore|mathjax_ignore"}}
