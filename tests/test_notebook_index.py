"""Which notebook uses which part of nmr_lite: ``docs/notebook_index.md``, generated, never written by hand.

:func:`notebook_index` reads every lesson (``notebooks/*.ipynb``) and solutions notebook
(``notebooks/solutions/*.ipynb``) with nbformat and ``ast`` (IPython's ``%`` and ``!`` lines are
left out) and collects what its code takes from nmr_lite:

* names imported with ``from nmr_lite.X import a, b`` (or ``from nmr_lite import refine``);
* attributes of an imported module: ``from nmr_lite.lessons import viz`` then ``viz.plot_levels``,
  ``import nmr_lite`` then ``nmr_lite.refine`` or ``nmr_lite.evaluation.metrics.psnr``.

Each name is resolved, through the package's own re-exports, to the module that defines it
(``nmr_lite.refine`` is ``nmr_lite.api.refine``). The resolution reads nmr_lite's source with ``ast``,
so it imports nothing. Run ``python tests/test_notebook_index.py`` to rewrite the index;
:func:`test_the_committed_index_is_up_to_date` fails when it is stale.
"""

import ast
from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "nmr_lite"
INDEX = ROOT / "docs" / "notebook_index.md"
REGENERATE = "python tests/test_notebook_index.py"


def module_file(module, package=PACKAGE):
    """The source file of ``nmr_lite`` or ``nmr_lite.X.Y`` (a subpackage's ``__init__.py``), or None if there is none."""
    parts = module.split(".")
    if parts[0] != "nmr_lite":
        return None
    base = package.joinpath(*parts[1:])
    candidates = [base.with_suffix(".py"), base / "__init__.py"] if len(parts) > 1 else [package / "__init__.py"]
    return next((path for path in candidates if path.is_file()), None)


def _top_level(tree):
    """The module-level statements of ``tree``, with those inside top-level ``if`` / ``try`` blocks."""
    todo, found = list(tree.body), []
    while todo:
        node = todo.pop(0)
        found.append(node)
        if isinstance(node, (ast.If, ast.Try)):
            todo += node.body + node.orelse + getattr(node, "finalbody", [])
            todo += [statement for handler in getattr(node, "handlers", []) for statement in handler.body]
    return found


def defining_module(module, name, package=PACKAGE):
    """``(module, kind)``: where the ``name`` that ``module`` offers is defined, following ``from nmr_lite.Y import``.

    ``kind`` is ``"module"`` when ``name`` is a submodule of ``module`` (``module`` is then the submodule),
    else ``"object"``.

    Raises
    ------
    LookupError
        If ``module`` neither defines nor imports ``name`` from nmr_lite.
    """
    if module_file(f"{module}.{name}", package):
        return f"{module}.{name}", "module"
    path = module_file(module, package)
    if path is None:
        raise LookupError(f"{module} is not a module of nmr_lite")
    for node in _top_level(ast.parse(path.read_text(), str(path))):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) and node.name == name:
            return module, "object"
        if isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            if any(isinstance(t, ast.Name) and t.id == name for t in targets):
                return module, "object"
        if isinstance(node, ast.ImportFrom) and node.level == 0 and (node.module or "").startswith("nmr_lite"):
            for alias in node.names:
                if (alias.asname or alias.name) == name:
                    return defining_module(node.module, alias.name, package)
    raise LookupError(f"{module} has no {name!r}")


def code_cells(path):
    """``(cell number, source)`` of every code cell of a notebook, IPython's ``%`` and ``!`` lines blanked."""
    cells = []
    for number, cell in enumerate(nbformat.read(path, as_version=4).cells):
        if cell.cell_type != "code" or cell.source.lstrip().startswith("%%"):
            continue
        lines = ["" if line.lstrip().startswith(("%", "!")) else line for line in cell.source.splitlines()]
        cells.append((number, "\n".join(lines)))
    return cells


def notebook_uses(path, package=PACKAGE):
    """The qualified names ``nmr_lite.<module>.<name>`` that the code of the notebook at ``path`` uses.

    Raises
    ------
    SyntaxError
        If a code cell does not parse (the message names the notebook and the cell).
    LookupError
        If the notebook takes a name that nmr_lite does not have.
    """
    modules, used = {}, set()  # local name -> the nmr_lite module it is bound to

    def take(module, name, where):
        try:
            found, kind = defining_module(module, name, package)
        except LookupError as exc:
            raise LookupError(f"{path.name}, {where}: {exc}") from None
        if kind == "object":
            used.add(f"{found}.{name}")
        return found if kind == "module" else None

    for number, source in code_cells(path):
        where = f"cell {number}"
        try:
            tree = ast.parse(source, f"{path.name}, {where}")
        except SyntaxError as exc:
            raise SyntaxError(f"{path.name}, {where} does not parse: {exc}") from None
        for node in ast.walk(tree):  # imports first: a cell's attribute uses may precede its import in walk order
            if isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name.split(".")[0] == "nmr_lite":
                        if module_file(alias.name, package) is None:
                            raise LookupError(f"{path.name}, {where}: {alias.name} is not a module of nmr_lite")
                        modules[alias.asname or "nmr_lite"] = alias.name if alias.asname else "nmr_lite"
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and (node.module or "").split(".")[0] == "nmr_lite":
                for alias in node.names:
                    if alias.name == "*":
                        raise LookupError(f"{path.name}, {where}: `from {node.module} import *` hides what it uses")
                    submodule = take(node.module, alias.name, where)
                    if submodule:
                        modules[alias.asname or alias.name] = submodule
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute):  # a chain's inner nodes resolve to a prefix of it: no harm
                chain = []
                while isinstance(node, ast.Attribute):
                    chain.insert(0, node.attr)
                    node = node.value
                if isinstance(node, ast.Name) and node.id in modules:
                    module = modules[node.id]
                    for attr in chain:  # down through submodules to the first object
                        module = take(module, attr, where)
                        if module is None:
                            break
    return used


def notebook_index(root=ROOT):
    """``{qualified name: {"lessons": [paths], "solutions": [paths]}}`` over the notebooks under ``root``."""
    index = {}
    for kind, folder in (("lessons", root / "notebooks"), ("solutions", root / "notebooks" / "solutions")):
        for path in sorted(folder.glob("*.ipynb")):
            for name in notebook_uses(path, root / "nmr_lite"):
                index.setdefault(name, {"lessons": [], "solutions": []})[kind].append(path)
    return dict(sorted(index.items(), key=lambda item: item[0].lower()))


def _links(paths, root):
    return ", ".join(f"[{p.name.split('_')[0]}](../{p.relative_to(root).as_posix()})" for p in paths)


def index_markdown(root=ROOT):
    """The text of ``docs/notebook_index.md``: one table row per nmr_lite object the notebooks use."""
    lessons = sorted((root / "notebooks").glob("*.ipynb"))
    rows = [f"| `{name.rpartition('.')[0]}` | `{name.rpartition('.')[2]}` | {_links(uses['lessons'], root)} "
            f"| {_links(uses['solutions'], root)} |" for name, uses in notebook_index(root).items()]
    return "\n".join([
        "# Which notebook uses which part of nmr_lite",
        "",
        f"Generated by `{REGENERATE}` from the code of the lesson notebooks (`notebooks/`) and their",
        "solutions (`notebooks/solutions/`): every name a notebook imports from nmr_lite or reaches as an",
        "attribute of an imported module, under the module that defines it. The test in the same file fails",
        "when this page is out of date. Objects that no notebook uses are not listed.",
        "",
        "Lessons: " + ", ".join(f"[{p.stem}](../{p.relative_to(root).as_posix()})" for p in lessons) + ".",
        "",
        "| Module | Name | Lessons | Solutions |",
        "|---|---|---|---|",
        *rows,
        "",
    ])


# ---------------------------------------------------------------------------
# tests


def test_the_committed_index_is_up_to_date():
    assert INDEX.is_file(), f"{INDEX.relative_to(ROOT)} is missing: write it with `{REGENERATE}`"
    assert INDEX.read_text() == index_markdown(), \
        f"{INDEX.relative_to(ROOT)} is out of date with the notebooks: rewrite it with `{REGENERATE}`"


def test_every_notebook_uses_the_package():
    index = notebook_index()
    for kind, folder in (("lessons", ROOT / "notebooks"), ("solutions", ROOT / "notebooks" / "solutions")):
        for path in sorted(folder.glob("*.ipynb")):
            assert any(path in uses[kind] for uses in index.values()), f"{path.name}: no use of nmr_lite found"


def _notebook(tmp_path, *sources):
    path = tmp_path / "nb.ipynb"
    nbformat.write(nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(s) for s in sources]), path)
    return path


def test_imports_module_attributes_and_dotted_uses_resolve_to_the_defining_module(tmp_path):
    path = _notebook(tmp_path,
                     "%matplotlib inline\nfrom nmr_lite.mesh.checks import validate_mesh, MeshError\n!ls",
                     "from nmr_lite.lessons import viz\nfrom nmr_lite.baselines import subdivision as schemes\n"
                     "viz.plot_levels(x).view\nschemes.loop_beta(3)",
                     "import nmr_lite\nV = nmr_lite.refine(V, F)\nnmr_lite.evaluation.metrics.psnr(0.1)\nnmr_lite.__version__",
                     "import nmr_lite.nmr.topology as topo\ntopo.Level._fields\nimport numpy as np\nnp.mean(V)")
    assert notebook_uses(path) == {
        "nmr_lite.mesh.checks.validate_mesh", "nmr_lite.mesh.checks.MeshError", "nmr_lite.lessons.viewers.plot_levels",
        "nmr_lite.baselines.subdivision.loop_beta", "nmr_lite.api.refine", "nmr_lite.evaluation.metrics.psnr",
        "nmr_lite.__version__", "nmr_lite.nmr.topology.Level"}


def test_a_name_the_package_lacks_is_an_error_naming_the_notebook(tmp_path):
    with pytest.raises(LookupError, match=r"nb\.ipynb, cell 1: nmr_lite\.lessons\.viz has no 'plot_everything'"):
        notebook_uses(_notebook(tmp_path, "x = 1", "from nmr_lite.lessons import viz\nviz.plot_everything()"))
    with pytest.raises(SyntaxError, match=r"nb\.ipynb, cell 0 does not parse"):
        notebook_uses(_notebook(tmp_path, "def f(:"))


if __name__ == "__main__":
    INDEX.write_text(index_markdown())
    print(f"wrote {INDEX.relative_to(ROOT)}")
