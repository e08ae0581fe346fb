"""The package's shape: one job per module, imports that only go down, no import tricks.

The import graph is read from the source with ``ast`` (nothing is imported),
so the test also catches imports hidden inside functions.
"""

import ast
import io
import subprocess
import sys
import textwrap
import tokenize
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "nmr_lite"

LAYERS = {
    "lessons.exercises": 0, "nmr.connectivity": 0, "nmr.loss": 0, "nmr.meshcnn_features": 0, "rules.domain": 0, "arguments": 0,
    "mesh.checks": 1, "mesh.files": 1, "nmr.descriptor": 1, "nmr.topology": 1, "rules.cad": 1,
    "adaptive.red_green": 2, "checkpoints.files": 2, "data.cad_parts": 2, "data.shapes": 2, "data.flat_shapes": 2, "data.ssp": 2, "evaluation.metrics": 2, "lessons.exercises_mesh": 2, "lessons.figures": 2, "mesh.io": 2, "nmr.operators": 2, "rules.flat_half_flaps": 2,
    "adaptive.policy": 3, "checkpoints.shipped": 3, "data.families": 3, "data.open_surfaces": 3, "data.pairs": 3, "data.real_meshes": 3, "lessons.viewers": 3, "nmr.model": 3,
    "baselines.neural_subdivision": 4, "baselines.subdivision": 4, "data.batches": 4, "data.open_families": 4, "data.open_shapes": 4, "lessons.explorer": 4,
    "data.datasets": 5, "lessons.exercises_network": 5, "lessons.viz": 5, "rules.layer": 5,
    "checkpoints.format": 6,
    "checkpoints.resume": 7, "rules.record": 7, "training.config": 7, "api": 7,
    "evaluation.benchmark": 8, "lessons.exercises_refinement": 8, "training.train": 8, "__init__": 8,
    "training.ablations": 9,
    "cli": 10,
}
"""Every module and its floor: a module may import only modules on lower floors."""

GROUND_FLOOR = ("nmr.connectivity", "nmr.loss", "nmr.meshcnn_features", "arguments", "lessons.exercises")

MAX_CODE_LINES = 400
"""Lines of code a module may hold (docstrings, comments and blank lines not counted): one job per module."""


def code_lines(text):
    """How many lines of ``text`` (Python source) hold code: not blank, not only a comment, not in a docstring."""
    docstrings = set()
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str):
            docstrings.update(range(node.lineno, node.end_lineno + 1))
    skip = {tokenize.COMMENT, tokenize.NL, tokenize.NEWLINE, tokenize.INDENT, tokenize.DEDENT, tokenize.ENDMARKER}
    lines = set()
    for token in tokenize.generate_tokens(io.StringIO(text).readline):
        if token.type not in skip:
            lines.update(range(token.start[0], token.end[0] + 1))
    return len(lines - docstrings)


def test_code_lines_counts_code_only():
    text = textwrap.dedent('''\
        """Module docstring,
        two lines."""

        # a comment
        def f(x):
            """Docstring."""
            return (x +
                    1)  # a trailing comment
        ''')
    assert code_lines(text) == 3


def _modules():
    """Every module of the package by its dotted name below ``nmr_lite`` (a subpackage's face as ``sub.__init__``)."""
    return {".".join(p.relative_to(PACKAGE).with_suffix("").parts): p for p in sorted(PACKAGE.rglob("*.py"))}


def _package_imports(tree):
    """``(module imported, line, at module level?)`` for every import of an nmr_lite module."""
    top_level = {id(node) for node in tree.body}
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "nmr_lite":
            module = node.module.partition(".")[2]
            names = [module] if module and module not in SUBPACKAGES else [
                ".".join(filter(None, (module, a.name))) for a in node.names]
            out += [(name, node.lineno, id(node) in top_level) for name in names]
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "nmr_lite":
                    out.append((".".join(parts[1:]) or "__init__", node.lineno, id(node) in top_level))
    return out


def _graph():
    graph = {}
    for name, path in _modules().items():
        imports = _package_imports(ast.parse(path.read_text(), str(path)))
        graph[name] = imports
    return graph


SUBPACKAGES = ("nmr", "baselines", "rules", "adaptive", "mesh", "evaluation", "data", "checkpoints", "training", "lessons")
"""The package's folders by job; each face (``__init__``) holds only a docstring."""


def test_every_module_has_a_floor():
    faces = {f"{sub}.__init__" for sub in SUBPACKAGES}
    assert set(_modules()) - faces == set(LAYERS), "place new modules in LAYERS (and remove deleted ones)"
    assert {name.partition(".")[0] for name in LAYERS if "." in name} == set(SUBPACKAGES)


@pytest.mark.parametrize("sub", SUBPACKAGES)
def test_a_subpackage_face_holds_only_its_docstring(sub):
    body = ast.parse((PACKAGE / sub / "__init__.py").read_text()).body
    assert len(body) == 1 and isinstance(body[0].value, ast.Constant), f"nmr_lite/{sub}/__init__.py holds code"


def test_the_papers_path_imports_nothing_outside_itself():
    """``nmr_lite.nmr`` is the paper's method as published: it imports no other part of the package."""
    problems = [f"nmr_lite.{name} imports nmr_lite.{target}" for name, imports in _graph().items()
                if name.startswith("nmr.") for target, _, _ in imports if not target.startswith("nmr.")]
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("name", ["nmr.model", "baselines.neural_subdivision", "baselines.subdivision"])
def test_the_networks_and_baselines_import_no_rule(name):
    """The network as published and the baselines hold no rule: the rules are a layer above them."""
    graph = _graph()
    seen, todo = set(), [name]
    while todo:  # everything the module imports, directly or not
        for target, _, _ in graph[todo.pop()]:
            if target not in seen:
                seen.add(target)
                todo.append(target)
    assert not [t for t in seen if t.startswith("rules.")], f"nmr_lite.{name} reaches {sorted(seen)}"


def test_imports_only_go_down_and_only_at_module_level():
    problems = []
    for name, imports in _graph().items():
        for target, line, top in imports:
            if not top:
                problems.append(f"nmr_lite.{name}:{line}: function-level import of nmr_lite.{target}")
            if target not in LAYERS:
                problems.append(f"nmr_lite.{name}:{line}: imports unknown nmr_lite.{target}")
            elif LAYERS[target] >= LAYERS[name]:
                problems.append(f"nmr_lite.{name}:{line}: imports nmr_lite.{target} from floor {LAYERS[name]} "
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
        assert not graph[name], f"nmr_lite.{name} imports {[t for t, _, _ in graph[name]]}"


@pytest.mark.parametrize("name", sorted(LAYERS))
def test_module_is_short_and_plain(name):
    path = _modules()[name]
    text = path.read_text()
    assert code_lines(text) <= MAX_CODE_LINES, f"{path.name} has {code_lines(text)} lines of code"
    tree = ast.parse(text)
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            assert all(a.name != "*" for a in node.names), f"{path.name}:{node.lineno}: import *"
        if isinstance(node, ast.Attribute) and node.attr == "path" and getattr(node.value, "id", None) == "sys":
            raise AssertionError(f"{path.name}:{node.lineno}: sys.path is edited or read")


MAX_POSITIONAL = 6
"""Positional parameters a function may take (``self`` and ``cls`` not counted): more go keyword-only or in a named structure."""

MAX_DOCSTRING_RATIO = 1.2
"""Docstring lines the library may hold per line of code: a docstring says what a function takes, returns and
refuses; measurements and narratives live in docs/."""


def docstring_lines(text):
    """How many lines of ``text`` (Python source) lie in string statements: module, class, function and attribute docstrings."""
    lines = set()
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str):
            lines.update(range(node.lineno, node.end_lineno + 1))
    return len(lines)


def test_docstring_lines_counts_string_statements():
    assert docstring_lines('"""Two\nlines."""\nx = 1\n"""One."""\n') == 3


def test_no_function_takes_more_than_six_positional_parameters():
    problems = []
    for name, path in _modules().items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                names = [a.arg for a in node.args.posonlyargs + node.args.args if a.arg not in ("self", "cls")]
                if len(names) > MAX_POSITIONAL:
                    problems.append(f"nmr_lite.{name}:{node.lineno}: {getattr(node, 'name', 'lambda')} takes "
                                    f"{len(names)} positional parameters")
    assert not problems, "\n".join(problems)


def test_docstrings_do_not_outweigh_the_code():
    texts = [path.read_text() for path in _modules().values()]
    docs, code = sum(map(docstring_lines, texts)), sum(map(code_lines, texts))
    assert docs <= MAX_DOCSTRING_RATIO * code, f"{docs} docstring lines against {code} lines of code ({docs / code:.2f}:1)"


ENVIRONMENT_READ = {
    "checkpoints.shipped": {"NMR_LITE_AUTHORS_RELEASE"},  # where the authors' release lies (AUTHORS_RELEASE_ENV)
    "training.train": {"WORLD_SIZE", "LOCAL_RANK"},  # torchrun's
    "cli": {"RANK"},  # torchrun's: only rank 0 prints
}
"""Every environment variable the library reads, by module."""


def environment_access(text):
    """``(reads, writes, other)`` of ``os.environ`` / ``os.getenv`` / ``os.putenv`` in ``text`` (Python source).

    ``reads``: the names read (a string constant, or a module-level constant holding one); ``writes``: the
    lines that set or delete a variable; ``other``: the lines that use ``os.environ`` in any other way.
    """
    tree = ast.parse(text)
    constants = {target.id: node.value.value for node in tree.body if isinstance(node, ast.Assign)
                 and isinstance(node.value, ast.Constant) for target in node.targets if isinstance(target, ast.Name)}

    def name_of(node):
        if isinstance(node, ast.Constant):
            return node.value
        return constants.get(getattr(node, "id", None), f"<unknown name at line {node.lineno}>")

    def is_environ(node):
        return isinstance(node, ast.Attribute) and node.attr == "environ"

    reads, writes, seen = set(), [], set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            if is_environ(node.func.value):  # os.environ.get(...), .setdefault(...), ...
                seen.add(id(node.func.value))
                if node.func.attr == "get":
                    reads.add(name_of(node.args[0]))
                else:
                    writes.append(node.lineno)
            elif node.func.attr == "getenv":
                reads.add(name_of(node.args[0]))
            elif node.func.attr in ("putenv", "unsetenv"):
                writes.append(node.lineno)
        elif isinstance(node, ast.Subscript) and is_environ(node.value):  # os.environ[...]
            seen.add(id(node.value))
            if isinstance(node.ctx, ast.Load):
                reads.add(name_of(node.slice))
            else:
                writes.append(node.lineno)
        elif isinstance(node, ast.Compare) and any(is_environ(c) for c in node.comparators):  # "X" in os.environ
            seen.update(id(c) for c in node.comparators)
            reads.add(name_of(node.left))
    other = [node.lineno for node in ast.walk(tree) if is_environ(node) and id(node) not in seen]
    return reads, sorted(writes), other


def test_environment_access_finds_reads_and_writes():
    text = textwrap.dedent("""\
        import os
        HOME = "HOME_DIR"
        a = os.environ.get("A", 1)
        b = os.environ[HOME]
        c = "C" in os.environ or os.getenv("D")
        os.environ["E"] = "1"
        os.environ.setdefault("F", "2")
        del os.environ["G"]
        os.putenv("H", "3")
        env = dict(os.environ)
        """)
    assert environment_access(text) == ({"A", "HOME_DIR", "C", "D"}, [6, 7, 8, 9], [10])


def test_the_library_reads_its_environment_variables_only_and_writes_none():
    """The library reads exactly the variables of ENVIRONMENT_READ, and sets, changes or deletes none."""
    reads, problems = {}, []
    for name, path in _modules().items():
        read, written, other = environment_access(path.read_text())
        if read:
            reads[name] = read
        problems += [f"nmr_lite.{name}:{line}: writes the environment" for line in written]
        problems += [f"nmr_lite.{name}:{line}: uses os.environ other than by reading a name" for line in other]
    assert not problems, "\n".join(problems)
    assert reads == ENVIRONMENT_READ


def test_test_files_share_helpers_through_the_fixtures_module_only():
    """A test file imports shared meshes and builders from tests/fixtures.py, never from another test file."""
    problems = []
    for path in sorted(PACKAGE.parent.joinpath("tests").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = [node.module or ""] if isinstance(node, ast.ImportFrom) else (
                [alias.name for alias in node.names] if isinstance(node, ast.Import) else [])
            for name in names:
                parts = name.split(".")
                local = parts[0] == "tests" or parts[0] == "conftest" or parts[0].startswith("test_")
                if local and name != "tests.fixtures":
                    problems.append(f"tests/{path.name}:{node.lineno}: imports {name}")
    assert not problems, "\n".join(problems)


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
