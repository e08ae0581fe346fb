"""Every public function and class says which notebook teaches it and shows an example.

For each module of :data:`MODULES`, every function and class defined there
(``obj.__module__`` is the module; names not starting with ``_``; constants
and a NamedTuple's fields are not functions or classes, so they are left out)
must have a docstring that mentions a notebook (``Taught in notebook 01.``, or
``Not used in the notebooks; ...``) and has a numpy-style ``Examples`` section
with at least one doctest. pytest's ``--doctest-modules`` runs those examples.
"""

import importlib
import inspect
import re

import pytest

MODULES = [
    "topology",
    "loss",
    "metrics",
    "subdivision",
    "ssp",
    "shapes",
    "model",
    "figures",
    "viewers",
    "explorer",
    "benchmark",
    "ablations",
]
"""Modules of ``nmr_lite`` held to this rule; append more as their docstrings are written."""

EXAMPLES = re.compile(r"^[ \t]*Examples[ \t]*\n[ \t]*-{3,}[ \t]*\n(.*)", re.MULTILINE | re.DOTALL)


def public_objects(module_name):
    """``(qualified name, object)`` of every public function and class defined in ``nmr_lite.<module_name>``."""
    module = importlib.import_module(f"nmr_lite.{module_name}")
    return [(f"{module.__name__}.{name}", obj) for name, obj in vars(module).items()
            if not name.startswith("_") and (inspect.isfunction(obj) or inspect.isclass(obj))
            and obj.__module__ == module.__name__]


PUBLIC = [pair for name in MODULES for pair in public_objects(name)]


@pytest.mark.parametrize("module_name", MODULES)
def test_module_has_public_objects(module_name):
    assert public_objects(module_name), f"nmr_lite.{module_name}: no public function or class found"


@pytest.mark.parametrize("qualname, obj", PUBLIC, ids=[q for q, _ in PUBLIC])
def test_docstring_names_a_notebook_and_has_examples(qualname, obj):
    doc = obj.__doc__  # not inspect.getdoc: a class must not borrow its base class's docstring
    assert doc and doc.strip(), f"{qualname}: no docstring"
    assert "notebook" in doc.lower(), f"{qualname}: the docstring names no notebook (e.g. 'Taught in notebook 01.')"
    match = EXAMPLES.search(doc)
    assert match, f"{qualname}: the docstring has no 'Examples' section (numpy style: a line 'Examples', then '--------')"
    assert ">>>" in match.group(1), f"{qualname}: the 'Examples' section holds no doctest ('>>> ...')"
