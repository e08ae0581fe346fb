"""The teaching notebooks are committed clean: no outputs, no execution counts.

They are executed by ``pytest`` itself through nbval (``--nbval-lax`` in pyproject's addopts,
``notebooks`` in testpaths); this file only checks what is committed.
"""

import ast
from pathlib import Path

import nbformat
import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").rglob("*.ipynb"))  # solutions too


def test_there_are_notebooks():
    assert NOTEBOOKS, "no notebooks found in notebooks/"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_is_committed_without_outputs(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    dirty = [i for i, cell in enumerate(nb.cells)
             if cell.cell_type == "code" and (cell.outputs or cell.execution_count is not None)]
    assert not dirty, (f"{path.name}: code cells {dirty} have outputs or execution counts; strip them with "
                       f"`jupyter nbconvert --clear-output --inplace {path}`")


LESSONS = [p for p in NOTEBOOKS if p.parent.name == "notebooks"]


@pytest.mark.parametrize("path", LESSONS, ids=[p.name for p in LESSONS])
def test_every_lesson_ends_with_exercises_and_has_solutions(path):
    nb = nbformat.read(path, as_version=4)
    headings = [i for i, cell in enumerate(nb.cells) if cell.cell_type == "markdown"
                and cell.source.lstrip().startswith("## Exercises")]
    assert headings, f"{path.name}: no '## Exercises' section"
    after = nb.cells[headings[-1] + 1:]
    assert not any(c.cell_type == "markdown" and c.source.lstrip().startswith("## ") for c in after), \
        f"{path.name}: the exercises are not the last section"
    assert sum("check" in c.source for c in after if c.cell_type == "code") >= 2, f"{path.name}: too few check cells"
    solutions = path.parent / "solutions" / f"{path.stem}_solutions.ipynb"
    assert solutions.is_file(), f"{path.name}: no reference solutions at {solutions}"


def _unguarded_figure_saves(tree, guarded=False):
    """Line numbers of the ``save_figure`` calls in ``tree`` that are not inside ``if WRITE_FIGURES:``."""
    if isinstance(tree, ast.If) and isinstance(tree.test, ast.Name) and tree.test.id == "WRITE_FIGURES":
        return [line for node in tree.orelse for line in _unguarded_figure_saves(node, guarded)]
    here = [tree.lineno] if (isinstance(tree, ast.Call) and getattr(tree.func, "attr", None) == "save_figure"
                             and not guarded) else []
    return here + [line for node in ast.iter_child_nodes(tree) for line in _unguarded_figure_saves(node, guarded)]


@pytest.mark.parametrize("path", LESSONS, ids=[p.name for p in LESSONS])
def test_figures_are_written_only_when_asked(path):
    """``docs/figures/`` changes only when a reader sets the notebook's ``WRITE_FIGURES`` flag (off when committed)."""
    code = [cell.source for cell in nbformat.read(path, as_version=4).cells if cell.cell_type == "code"]
    saving = [i for i, source in enumerate(code) if "save_figure(" in source]
    assert saving, f"{path.name} saves no figure: drop its WRITE_FIGURES flag and this notebook from the README's figures"
    assert "\nWRITE_FIGURES = False  #" in "\n" + code[0], f"{path.name}: its first code cell sets no WRITE_FIGURES = False"
    unguarded = [(i, line) for i in saving for line in _unguarded_figure_saves(ast.parse(code[i]))]
    assert not unguarded, f"{path.name}: save_figure outside `if WRITE_FIGURES:` (code cell, line): {unguarded}"
