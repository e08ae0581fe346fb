"""The README and docs/ say what works: every quoted command parses, every file they name exists.

The documents checked are ``README.md``, ``docs/*.md`` and ``data_small/README.md``.

Commands. Every ``nmr-lite ...`` (or ``python -m nmr_lite.cli ...``) in a
fenced code block or in inline code is parsed with the parser of
:func:`nmr_lite.cli.build_parser`, without running anything. The rules, all
explicit:

* ``...`` stands for arguments left out and is dropped; ``[...]`` marks
  optional arguments, which are parsed as if given; ``a|b|c`` is parsed once
  per alternative;
* a single capital letter (``--levels N``) stands for a number and is read as
  ``1``; other capitalised placeholders (``INPUT``, ``DATA_DIR``, ``CKPT.pt``)
  are passed as they are, which argparse accepts wherever a path goes;
* an inline span may name a sub-command and some of its options without the
  required arguments (``nmr-lite train --boundary``): then the sub-command
  must exist and every ``--option`` named must be one of its options. A code
  block is a command to copy, so it must parse in full;
* ``python -m nmr_lite.MODULE`` must name a module that runs as a script.

Files. Every link target (relative to the document) and every path written
from the repository root (``data_small/``, ``docs/``, ``notebooks/``,
``nmr_lite/``, ``tests/``, ``benchmarks/``, ``.ci/``, and the top-level
install files) must exist; a link to a heading of a Markdown file must name
one of its headings. A path that does not exist as written may be a pattern:
``*``, ``{a,b}`` and capitalised placeholders (``NAME_coarse.EXT``, ``NN``)
are then read as wildcards, and the pattern must match at least one file.
Paths under other folders (``out/``, ``runs/``, ``my_pairs/``) are what the
commands write, and are not checked.
"""

import argparse
import importlib
import itertools
import re
import shlex
from pathlib import Path

import pytest

from nmr_lite.cli import OneLineParser, build_parser

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), ROOT / "data_small" / "README.md"]
README_MAX_LINES = 300
HISTORY_PHRASES = [r"\bno longer\b", r"\bused to\b", r"\bprevious(ly)?\b", r"\bBefore,", r"\bformerly\b",
                   r"\bthis round\b"]
"""Changelog prose: the repository describes what is, not what was (case-insensitive, except ``Before,``)."""

REPO_ROOTS = ("data_small", "docs", "notebooks", "nmr_lite", "tests", "benchmarks", ".ci")
TOP_LEVEL_FILES = ("requirements.txt", "environment.yml", "pyproject.toml")
NOT_AFTER = r"(?<![\w./-])"  # a path starts the word: not inside a relative path like ../data_small
PATH = re.compile(NOT_AFTER + "((?:" + "|".join(map(re.escape, REPO_ROOTS)) + r")/[\w./*-]*(?:\{[^}\s]*\}[\w./*-]*)*)")
TOP_FILE = re.compile(NOT_AFTER + "(" + "|".join(map(re.escape, TOP_LEVEL_FILES)) + r")\b")
LINK = re.compile(r"\]\(([^)\s]+)\)")
PLACEHOLDER = re.compile(r"[A-Z][A-Z0-9]+(?:_[A-Z0-9]+)*")
FENCE = re.compile(r"^```")


class ParseError(Exception):
    """What argparse would print before exiting."""


def _raise(self, message):
    raise ParseError(message)


def _split(markdown):
    """``(code blocks, prose)`` of a Markdown text: fenced blocks as ``(line, text)``, the rest as one string.

    Fenced lines are blanked in the prose, so its line numbers stay right.
    """
    blocks, prose, block, start = [], [], None, 0
    for number, line in enumerate(markdown.splitlines(), 1):
        if FENCE.match(line):
            if block is None:
                block, start = [], number + 1
            else:
                blocks.append((start, "\n".join(block)))
                block = None
            prose.append("")
        elif block is not None:
            block.append(line)
            prose.append("")
        else:
            prose.append(line)
    return blocks, "\n".join(prose)


def _line(text, offset):
    return text.count("\n", 0, offset) + 1


def _inline_spans(prose):
    """``(line, code)`` for every inline code span (it may run over a line break, not over a blank line)."""
    for match in re.finditer(r"`([^`]+)`", prose):
        if "\n\n" not in match.group(1):
            yield _line(prose, match.start()), " ".join(match.group(1).replace("\\|", "|").split())


def _shell_commands(block):
    """``(line offset, tokens)`` of every simple command in a code block.

    Continuation lines are joined, comments dropped, and commands split at
    ``&&``, ``||``, ``;`` and a pipe ``|``.
    """
    pending, first = "", 0
    for offset, line in enumerate(block.splitlines()):
        if not pending:
            first = offset
        if line.endswith("\\"):
            pending += line[:-1] + " "
            continue
        line, pending = pending + line, ""
        try:
            tokens = shlex.split(line, comments=True)
        except ValueError:
            tokens = line.split()
        command = []
        for token in tokens + ["&&"]:
            if token in ("&&", "||", ";", "|"):
                if command:
                    yield first, command
                command = []
            else:
                command.append(token)


def _cli_argv(tokens):
    """The arguments after ``nmr-lite`` (or ``-m nmr_lite.cli``) in ``tokens``; ``None`` if it calls neither."""
    for i, token in enumerate(tokens):
        if token.split("/")[-1] == "nmr-lite" or (token == "nmr_lite.cli" and i and tokens[i - 1] == "-m"):
            return tokens[i + 1:]
    return None


def _script_modules(tokens):
    """The ``nmr_lite.X`` modules that ``tokens`` runs with ``-m`` (other than the CLI)."""
    return [t for i, t in enumerate(tokens) if i and tokens[i - 1] == "-m" and t.startswith("nmr_lite.")
            and t != "nmr_lite.cli"]


def _variants(argv):
    """The argument lists a written command stands for (the rules in the module docstring)."""
    tokens = []
    for token in argv:
        if token in ("...", "…"):
            continue
        token = token.removeprefix("[").removesuffix("]")
        tokens.append(["1"] if re.fullmatch(r"[A-Z]", token) else token.split("|"))
    first = [alternatives[0] for alternatives in tokens]
    out = [first]
    for i, alternatives in enumerate(tokens):
        out += [first[:i] + [alternative] + first[i + 1:] for alternative in alternatives[1:]]
    return out


def _subcommands(parser):
    (action,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return action.choices


def check_command(argv, inline):
    """Problems with one written command line (arguments after ``nmr-lite``), as strings; empty if it parses."""
    parser = build_parser()
    problems = []
    for variant in _variants(argv):
        try:
            parser.parse_args(variant)
        except ParseError as exc:
            message = str(exc)
            partial = message.startswith("the following arguments are required") or "expected" in message
            if not (inline and partial):
                problems.append(f"{' '.join(variant)!r}: {message}")
                continue
            subcommands = _subcommands(parser)
            if not variant:
                continue
            if variant[0] not in subcommands:
                problems.append(f"{' '.join(variant)!r}: no sub-command {variant[0]!r}")
                continue
            options = subcommands[variant[0]]._option_string_actions
            unknown = [t for t in variant[1:] if t.startswith("--") and t.split("=")[0] not in options]
            if unknown:
                problems.append(f"{' '.join(variant)!r}: nmr-lite {variant[0]} has no option {', '.join(unknown)}")
        except SystemExit as exc:
            problems.append(f"{' '.join(variant)!r}: exits with status {exc.code} while parsing")
    return problems


def _module_runs(module):
    path = ROOT.joinpath(*module.split(".")).with_suffix(".py")
    return path.exists() and 'if __name__ == "__main__":' in path.read_text()


def command_problems(markdown, name):
    """Every quoted command of a Markdown text that does not parse, as ``name:line: problem``."""
    blocks, prose = _split(markdown)
    found = [(start + offset, tokens, False) for start, block in blocks for offset, tokens in _shell_commands(block)]
    for number, code in _inline_spans(prose):
        try:
            tokens = shlex.split(code)
        except ValueError:
            tokens = code.split()
        found.append((number, tokens, True))
    problems = []
    for number, tokens, inline in found:
        for module in _script_modules(tokens):
            if not _module_runs(module):
                problems.append(f"{name}:{number}: python -m {module} runs nothing ({module.replace('.', '/')}.py "
                                f"has no __main__ block); the command line is nmr-lite")
        argv = _cli_argv(tokens)
        if argv is not None:
            problems += [f"{name}:{number}: {p}" for p in check_command(argv, inline)]
    return problems


def count_commands(markdown):
    """How many ``nmr-lite`` commands :func:`command_problems` checks in a Markdown text."""
    blocks, prose = _split(markdown)
    tokens = [t for _, block in blocks for _, t in _shell_commands(block)]
    tokens += [code.split() for _, code in _inline_spans(prose)]
    return sum(_cli_argv(t) is not None for t in tokens)


def _slug(heading):
    """GitHub's anchor of a heading."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def anchors(path):
    _, prose = _split(path.read_text())
    return {_slug(m.group(1)) for m in re.finditer(r"^#{1,6} (.+)$", prose, re.MULTILINE)}


def _glob(written):
    """A written path as glob patterns, one per ``{a,b}`` choice (the rules in the module docstring).

    ``None`` if it is no pattern.
    """
    pattern = PLACEHOLDER.sub("*", written.replace("…", "*"))
    parts = re.split(r"\{([^}]*)\}", pattern)  # text, choices, text, choices, ..., text
    if pattern == written and len(parts) == 1 and "*" not in written:
        return None
    choices = [part.split(",") for part in parts[1::2]]
    return ["".join(itertools.chain.from_iterable(itertools.zip_longest(parts[::2], chosen, fillvalue="")))
            for chosen in itertools.product(*choices)]


def _exists(base, written):
    written = written.rstrip(".")
    if (base / written).exists():
        return True
    patterns = _glob(written)
    return patterns is not None and all(any(base.glob(p)) for p in patterns)


def path_problems(markdown, where, name):
    """Every file or heading a Markdown text at ``where`` names that does not exist, as ``name:line: problem``."""
    problems = []
    for match in LINK.finditer(markdown):
        target = match.group(1)
        if re.match(r"[a-z]+:", target):
            continue  # a URL
        file, _, anchor = target.partition("#")
        path = (where.parent / file) if file else where
        line = _line(markdown, match.start())
        if not _exists(where.parent, file or where.name):
            problems.append(f"{name}:{line}: no such file {file}")
        elif anchor and path.suffix == ".md" and anchor not in anchors(path):
            problems.append(f"{name}:{line}: {file or name} has no heading #{anchor}")
    for regex in (PATH, TOP_FILE):
        for match in regex.finditer(markdown):
            if not _exists(ROOT, match.group(1)):
                problems.append(f"{name}:{_line(markdown, match.start())}: no such file {match.group(1).rstrip('.')}")
    return list(dict.fromkeys(problems))  # a link written as a path is named once


def _name(path):
    return str(path.relative_to(ROOT))


@pytest.fixture
def argparse_raises(monkeypatch):
    """argparse raises :class:`ParseError` instead of printing usage and exiting."""
    monkeypatch.setattr(argparse.ArgumentParser, "error", _raise)
    monkeypatch.setattr(OneLineParser, "error", _raise)


@pytest.mark.parametrize("doc", DOCS, ids=_name)
def test_every_quoted_command_parses(doc, argparse_raises):
    problems = command_problems(doc.read_text(), _name(doc))
    assert not problems, "\n".join(problems)


def test_the_commands_are_found():
    counts = {_name(doc): count_commands(doc.read_text()) for doc in DOCS}
    print(counts)
    assert counts["README.md"] >= 3 and counts["docs/training.md"] >= 8 and counts["docs/results.md"] >= 3, counts


@pytest.mark.parametrize("doc", DOCS, ids=_name)
def test_every_named_file_exists(doc):
    problems = path_problems(doc.read_text(), doc, _name(doc))
    assert not problems, "\n".join(problems)


PYTHON_IMPORT = re.compile(r"from (nmr_lite(?:\.\w+)*) import ([\w, ]+)")


def import_problems(text, where):
    """The ``from nmr_lite... import name`` of a doc (its snippets and ``python -c`` lines) that name nothing."""
    problems = []
    for module, names in PYTHON_IMPORT.findall(text):
        try:
            loaded = importlib.import_module(module)
        except ImportError:
            problems.append(f"{where}: no module {module}")
            continue
        problems += [f"{where}: {module} has no {name.strip()}" for name in names.split(",")
                     if name.strip() and not hasattr(loaded, name.strip())]
    return problems


@pytest.mark.parametrize("doc", DOCS, ids=_name)
def test_every_import_a_doc_shows_exists(doc):
    problems = import_problems(doc.read_text(), _name(doc))
    assert not problems, "\n".join(problems)


def test_the_import_check_finds_a_stale_import():
    assert import_problems("python -c \"from nmr_lite.api import record_domain\"", "x.md") == [
        "x.md: nmr_lite.api has no record_domain"]
    assert import_problems("from nmr_lite.rules.record import record_domain", "x.md") == []


def test_the_readme_is_short():
    lines = len((ROOT / "README.md").read_text().splitlines())
    assert lines <= README_MAX_LINES, f"README.md has {lines} lines (at most {README_MAX_LINES}): move details to docs/"


def test_the_readme_links_every_doc():
    readme = (ROOT / "README.md").read_text()
    missing = [p.name for p in sorted((ROOT / "docs").glob("*.md")) if f"(docs/{p.name})" not in readme]
    assert not missing, f"README.md does not link {', '.join(missing)}"


@pytest.mark.parametrize("doc", DOCS, ids=_name)
def test_no_history_prose(doc):
    problems = []
    for number, line in enumerate(doc.read_text().splitlines(), 1):
        for phrase in HISTORY_PHRASES:
            flags = 0 if phrase == r"\bBefore," else re.IGNORECASE
            if match := re.search(phrase, line, flags):
                problems.append(f"{_name(doc)}:{number}: {match.group(0)!r}: {line.strip()[:100]}")
    assert not problems, "describe what is, not what was:\n" + "\n".join(problems)


# The checks themselves find what they are for.

BROKEN = """Text with `nmr-lite refine in.obj -o out.obj --levls 3` and `nmr-lite train --no-such-flag`.

```bash
OMP_NUM_THREADS=1 nmr-lite eval data_small/test --methods loop -o out/x \\
    --levels 1 two
python -m nmr_lite.training.ablations data_small/fish_train --test data_small/test -o out/a
nmr-lite refine INPUT -o OUTPUT --levels N [--method nmr|loop|spline]
```

See `data_small/no_such_folder/x.obj`, `docs/figures/NN_none.png` and [a link](docs/reference.md#no-such-heading).
"""


def test_the_checks_find_broken_commands(argparse_raises):
    problems = command_problems(BROKEN, "broken.md")
    text = "\n".join(problems)
    print(text)
    assert "broken.md:1: 'refine in.obj -o out.obj --levls 3'" in text
    assert "nmr-lite train has no option --no-such-flag" in text
    assert "broken.md:4:" in text and "'two'" in text
    assert "broken.md:6: python -m nmr_lite.training.ablations runs nothing" in text
    assert "python -m nmr_lite.training.ablations runs nothing" in text
    assert "'spline'" in text and "invalid choice" in text
    assert len(problems) == 5, text


def test_the_checks_accept_good_commands(argparse_raises):
    good = ("`nmr-lite refine INPUT -o OUTPUT --levels N [--method nmr|loop] [--device cpu|cuda] [--all-levels]`, "
            "`nmr-lite train --boundary --init nmr-mix`, `nmr-lite eval`, "
            "`python -m torch.distributed.run -m nmr_lite.cli train DATA --val VAL -o RUN`\n\n"
            "```bash\nnmr-lite eval DATA_DIR --methods loop CKPT.pt ... --levels 1 2 -o OUT_DIR [--samples 100]\n```\n")
    assert count_commands(good) == 5
    assert command_problems(good, "good.md") == []


def test_the_checks_find_missing_files():
    problems = path_problems(BROKEN, ROOT / "README.md", "broken.md")
    text = "\n".join(problems)
    assert "no such file data_small/no_such_folder/x.obj" in text
    assert "no such file docs/figures/NN_none.png" in text
    assert "docs/reference.md has no heading #no-such-heading" in text
    assert len(problems) == 3, text
    good = "`data_small/test/NAME_coarse.ply`, `notebooks/NN_*.ipynb`, `data_small/fish_train/fish_00{0,1}.npz`."
    assert path_problems(good, ROOT / "README.md", "good.md") == []
