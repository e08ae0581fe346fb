"""Every public function and class shows an example; docstrings point only at what exists, never at a notebook.

For every module of ``nmr_lite`` (:data:`MODULES`), every function and class defined there
(``obj.__module__`` is the module; names not starting with ``_``; constants and a NamedTuple's
fields are not functions or classes, so they are left out) must have a docstring with a
numpy-style ``Examples`` section holding at least one doctest. pytest's ``--doctest-modules``
runs those examples.

Every Sphinx cross-reference in a docstring (``:func:`...```, ``:class:`...```, ...) names something
that exists, so a moved or renamed function cannot leave stale pointers behind.

Which notebook uses what is generated (``docs/notebook_index.md``, ``tests/test_notebook_index.py``),
so a docstring names no notebook by number or file name: such a hand-written cross-reference goes
stale as soon as a notebook changes.
"""

import ast
import dataclasses
import importlib
import inspect
import pkgutil
import re
from pathlib import Path

import pytest

import nmr_lite
from nmr_lite.training.config import TrainConfig

MODULES = sorted(info.name.partition(".")[2] for info in pkgutil.walk_packages(nmr_lite.__path__, "nmr_lite."))
"""Every module of ``nmr_lite``: all are held to the rule."""

EXAMPLES = re.compile(r"^[ \t]*Examples[ \t]*\n[ \t]*-{3,}[ \t]*\n(.*)", re.MULTILINE | re.DOTALL)

NOTEBOOK_REFERENCE = re.compile(r"\bnotebooks?\s+\d|\b\d\d_[a-z]+_[a-z]+", re.IGNORECASE)
"""``notebook 04``, ``notebooks 01, 03 and 05``, ``Notebook 01 (section 5)``, ``04_train_single_fish``."""


def public_objects(module_name):
    """``(qualified name, object)`` of every public function and class defined in ``nmr_lite.<module_name>``."""
    module = importlib.import_module(f"nmr_lite.{module_name}")
    return [(f"{module.__name__}.{name}", obj) for name, obj in vars(module).items()
            if not name.startswith("_") and (inspect.isfunction(obj) or inspect.isclass(obj))
            and obj.__module__ == module.__name__]


PUBLIC = [pair for name in MODULES for pair in public_objects(name)]


def docstrings(path):
    """``(line, text)`` of every string statement in a source file: module, class, function and attribute docstrings."""
    return sorted((node.lineno, node.value.value) for node in ast.walk(ast.parse(path.read_text(), str(path)))
                  if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant)
                  and isinstance(node.value.value, str))


PACKAGE = Path(nmr_lite.__file__).parent
SOURCES = sorted(PACKAGE.rglob("*.py"))


def test_every_module_is_found():
    assert {"nmr.topology", "api", "lessons.viz"} <= set(MODULES), f"pkgutil found only {MODULES}"


@pytest.mark.parametrize("module_name", MODULES)
def test_module_has_a_docstring(module_name):
    module = importlib.import_module(f"nmr_lite.{module_name}")
    assert module.__doc__ and module.__doc__.strip(), f"nmr_lite.{module_name}: no module docstring"


@pytest.mark.parametrize("qualname, obj", PUBLIC, ids=[q for q, _ in PUBLIC])
def test_docstring_has_examples(qualname, obj):
    doc = obj.__doc__  # not inspect.getdoc: a class must not borrow its base class's docstring
    assert doc and doc.strip(), f"{qualname}: no docstring"
    match = EXAMPLES.search(doc)
    assert match, f"{qualname}: the docstring has no 'Examples' section (numpy style: a line 'Examples', then '--------')"
    assert ">>>" in match.group(1), f"{qualname}: the 'Examples' section holds no doctest ('>>> ...')"


@pytest.mark.parametrize("path", SOURCES, ids=[p.name for p in SOURCES])
def test_no_docstring_names_a_notebook(path):
    found = [f"{path.name}:{line + text[:match.start()].count(chr(10))}: {match.group(0)!r}"
             for line, text in docstrings(path) for match in NOTEBOOK_REFERENCE.finditer(text)]
    assert not found, ("docstrings name notebooks (a hand-written cross-reference goes stale; "
                       "docs/notebook_index.md lists who uses what):\n" + "\n".join(found))


def test_the_notebook_check_catches_what_it_is_for(tmp_path):
    path = tmp_path / "m.py"
    path.write_text('"""Taught in notebook 04."""\n\ndef f():\n    """Used in notebooks 01, 03 and 05; see\n    '
                    '04_train_single_fish."""\n\nX = 1\n"""As Notebook 02 (section 3) shows."""\n'
                    '"""Viewers for notebooks; pip install \'nmr_lite[notebooks]\'."""\n')
    found = [(line, match.group(0)) for line, text in docstrings(path) for match in NOTEBOOK_REFERENCE.finditer(text)]
    assert found == [(1, "notebook 0"), (4, "notebooks 0"), (4, "04_train_single"), (8, "Notebook 0")]


ROLE = re.compile(r":(?:func|class|mod|data|meth|attr|exc):`~?([\w.]+)`")
"""A Sphinx cross-reference in a docstring: ``:func:`nmr_lite.api.refine```, ``:meth:`NMR.refine_level```, ..."""


def _imported_here(module, name, value):
    """Whether ``module.name`` is a function or class of nmr_lite that ``module`` only imports (and does not export)."""
    return (inspect.ismodule(module) and module.__name__.startswith("nmr_lite")
            and (inspect.isfunction(value) or inspect.isclass(value)) and value.__module__ != module.__name__
            and name not in getattr(module, "__all__", ()))


def resolves(target, scopes):
    """Whether ``target`` names a module or an object (or a dataclass field) from one of ``scopes`` or absolutely.

    A short name resolves in its module's namespace, imports included (``:func:`validate_mesh``` where
    the module imports it). A full ``nmr_lite.X.name`` must name the module that defines it (or one that
    exports it in ``__all__``, as ``nmr_lite.refine``), not one that only imports it.
    """
    for dotted in [f"{scope}.{target}" for scope in scopes] + [target]:
        parts = dotted.split(".")
        for split in range(len(parts), 0, -1):  # the longest importable module prefix, then attributes
            try:
                obj = importlib.import_module(".".join(parts[:split]))
            except ImportError:
                continue
            for k, attr in enumerate(parts[split:], split):
                fields = {f.name for f in dataclasses.fields(obj)} if dataclasses.is_dataclass(obj) else set()
                if k == len(parts) - 1 and attr in fields:
                    return True
                value = getattr(obj, attr, None)
                if value is None or (target.startswith("nmr_lite.") and _imported_here(obj, attr, value)):
                    break
                obj = value
            else:
                return True
            break
    return False


def cross_references(path, module):
    """``(line, target, scopes)`` of every cross-reference in the docstrings of ``path``, scopes innermost first."""
    found = []

    def visit(node, scopes):
        for child in ast.iter_child_nodes(node):
            inner = [f"{scopes[0]}.{child.name}", *scopes] if isinstance(child, ast.ClassDef) else scopes
            if isinstance(child, ast.Expr) and isinstance(child.value, ast.Constant) and isinstance(child.value.value, str):
                found.extend((child.lineno, target, scopes) for target in ROLE.findall(child.value.value))
            visit(child, inner)

    visit(ast.parse(path.read_text(), str(path)), [module])
    return found


@pytest.mark.parametrize("path", SOURCES, ids=[p.name for p in SOURCES])
def test_every_cross_reference_in_a_docstring_resolves(path):
    parts = path.relative_to(PACKAGE).with_suffix("").parts
    module = ".".join(("nmr_lite",) + (parts[:-1] if parts[-1] == "__init__" else parts))
    stale = [f"{path.name}:{line}: `{target}`" for line, target, scopes in cross_references(path, module)
             if not resolves(target, scopes)]
    assert not stale, "docstrings refer to names that do not exist (moved or renamed?):\n" + "\n".join(stale)


def test_a_stale_cross_reference_does_not_resolve():
    assert resolves("nmr_lite.data.batches.load_samples", ["nmr_lite.mesh.checks"])
    assert resolves("refine_level", ["nmr_lite.nmr.model.NMR", "nmr_lite.nmr.model"])  # a method, from inside its class
    assert resolves("TrainConfig.model_kwargs", ["nmr_lite.training.config"])  # a dataclass field without a class attribute
    assert not resolves("nmr_lite.training.train.load_samples", ["nmr_lite.mesh.checks"])
    assert not resolves("load_mesh", ["nmr_lite.mesh.checks"])
    assert resolves("validate_mesh", ["nmr_lite.data.shapes"])  # imported there: a short name reads as that import


def test_train_config_docstring_lists_each_fields_choices():
    # the docstring writes ``name : {"a", "b"}`` by hand; the field's ``choices`` are what the command line takes
    documented = dict(re.findall(r"^    (\w+) : \{(.*)\}$", TrainConfig.__doc__, flags=re.M))
    with_choices = {f.name: f.metadata["choices"] for f in dataclasses.fields(TrainConfig) if "choices" in f.metadata}
    assert with_choices and documented.keys() == with_choices.keys()
    for name, choices in with_choices.items():
        assert re.findall(r'"(\w+)"', documented[name]) == list(choices), name
