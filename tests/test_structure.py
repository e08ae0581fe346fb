"""The package's shape: one job per module, imports that only go down, no import tricks.

The import graph is read from the source with ``ast`` (nothing is imported),
so the test also catches imports hidden inside functions.
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "nmr_lite"

LAYERS = {
    # ground floor: geometry and losses that need nothing of the package
    "topology": 0, "loss": 0,
    "mesh": 1, "descriptor": 1, "operators": 1,
    "metrics": 2, "subdivision": 2, "ssp": 2, "shapes": 2, "model": 2, "figures": 2,
    "data": 3, "neural_subdivision": 3, "families": 3, "viewers": 3,
    "checkpoint": 4, "datasets": 4, "explorer": 4,
    "api": 5, "train": 5, "viz": 5,
    "benchmark": 6,
    "ablations": 7,
    "cli": 8,
    "__init__": 9,
}
"""Every module and its floor: a module may import only modules on lower floors."""

GROUND_FLOOR = ("topology", "loss")

MAX_LINES = 650  # "about 600": one job per module


def _modules():
    return {p.stem: p for p in sorted(PACKAGE.glob("*.py"))}


def _package_imports(tree):
    """``(module imported, line, at module level?)`` for every import of an nmr_lite module."""
    top_level = {id(node) for node in tree.body}
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "nmr_lite":
            parts = node.module.split(".")
            names = [parts[1]] if len(parts) > 1 else [a.name for a in node.names]
            out += [(name, node.lineno, id(node) in top_level) for name in names]
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "nmr_lite":
                    out.append((parts[1] if len(parts) > 1 else "__init__", node.lineno, id(node) in top_level))
    return out


def _graph():
    graph = {}
    for name, path in _modules().items():
        imports = _package_imports(ast.parse(path.read_text(), str(path)))
        graph[name] = imports
    return graph


def test_every_module_has_a_floor():
    assert set(_modules()) == set(LAYERS), "place new modules in LAYERS (and remove deleted ones)"


def test_imports_only_go_down_and_only_at_module_level():
    problems = []
    for name, imports in _graph().items():
        for target, line, top in imports:
            if not top:
                problems.append(f"nmr_lite/{name}.py:{line}: function-level import of nmr_lite.{target}")
            if target not in LAYERS:
                problems.append(f"nmr_lite/{name}.py:{line}: imports unknown nmr_lite.{target}")
            elif LAYERS[target] >= LAYERS[name]:
                problems.append(f"nmr_lite/{name}.py:{line}: imports nmr_lite.{target} from floor {LAYERS[name]} "
                                f"(it is on floor {LAYERS[target]})")
    assert not problems, "\n".join(problems)


def find_cycle(graph):
    """A cycle of ``graph`` (node -> set of nodes) as a list ``[a, b, ..., a]``, or None."""
    done, path = set(), []

    def visit(node):
        if node in path:
            return path[path.index(node):] + [node]
        if node in done:
            return None
        path.append(node)
        for target in sorted(graph.get(node, ())):
            cycle = visit(target)
            if cycle:
                return cycle
        path.pop()
        done.add(node)
        return None

    for node in sorted(graph):
        cycle = visit(node)
        if cycle:
            return cycle
    return None


def test_find_cycle_finds_one():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_import_graph_is_acyclic():
    graph = {name: {t for t, _, _ in imports} for name, imports in _graph().items()}
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_ground_floor_imports_nothing_of_the_package():
    graph = _graph()
    for name in GROUND_FLOOR:
        assert not graph[name], f"nmr_lite/{name}.py imports {[t for t, _, _ in graph[name]]}"


@pytest.mark.parametrize("name", sorted(LAYERS))
def test_module_is_short_and_plain(name):
    path = PACKAGE / f"{name}.py"
    text = path.read_text()
    assert len(text.splitlines()) <= MAX_LINES, f"{path.name} has {len(text.splitlines())} lines"
    tree = ast.parse(text)
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            assert all(a.name != "*" for a in node.names), f"{path.name}:{node.lineno}: import *"
        if isinstance(node, ast.Attribute) and node.attr == "path" and getattr(node.value, "id", None) == "sys":
            raise AssertionError(f"{path.name}:{node.lineno}: sys.path is edited or read")


def test_the_library_reads_one_environment_variable_only():
    """Only the location of the authors' release is a setting from the environment."""
    readers = []
    for name, path in _modules().items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Attribute) and node.attr == "environ":
                readers.append((name, node.lineno))
    names = {name for name, _ in readers}
    assert names <= {"checkpoint", "train", "cli"}, readers  # train/cli: torchrun's RANK / WORLD_SIZE
    text = (PACKAGE / "checkpoint.py").read_text()
    assert "AUTHORS_RELEASE_ENV" in text


def test_core_dependencies_alone_import_the_package_and_refine(tmp_path):
    """``import nmr_lite`` and ``nmr-lite refine`` work without the notebook and data extras."""
    blocked = ["ipywidgets", "pythreejs", "meshplot", "pymeshlab", "IPython", "jupyterlab", "nbval"]
    script = f"""
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {blocked!r}:
            raise ImportError(f"blocked for this test: {{name}}")
sys.meta_path.insert(0, Block())
import trimesh
trimesh.creation.icosphere(1).export({str(tmp_path / "ico.obj")!r})
import nmr_lite
from nmr_lite.cli import main
assert main(["refine", {str(tmp_path / "ico.obj")!r}, "-o", {str(tmp_path / "out.obj")!r}, "--levels", "1"]) == 0
assert main(["refine", {str(tmp_path / "ico.obj")!r}, "-o", {str(tmp_path / "loop.obj")!r}, "--method", "loop"]) == 0
"""
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "out.obj").is_file() and (tmp_path / "loop.obj").is_file()
