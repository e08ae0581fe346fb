"""The ``nmr-lite`` command line: every sub-command's arguments and the adapter that runs it.

The library functions do the work; this module only parses, calls them and
prints. The adapters (``_refine_command``, ``_train_command``, ...) are
internal: :func:`main` and :func:`build_parser` are the public entry points.
``python -m nmr_lite.cli`` is the same program (torchrun uses it:
``python -m torch.distributed.run --nproc_per_node 2 -m nmr_lite.cli train ...``).
"""

import argparse
import functools
import os
import sys
import time
import warnings
from dataclasses import MISSING, fields

import numpy as np

from nmr_lite.training.ablations import SHORT_SCHEDULE, TABLES, run_ablations
from nmr_lite.api import iter_refine
from nmr_lite.arguments import ArgumentError, check_device, check_int, check_path
from nmr_lite.evaluation.benchmark import run_benchmark
from nmr_lite.checkpoints.files import CheckpointError
from nmr_lite.checkpoints.format import load_checkpoint
from nmr_lite.checkpoints.shipped import DEFAULT_INPUT, INPUT_KINDS, MADE_FOR, PRETRAINED
from nmr_lite.data.pairs import COARSE_STYLES, PLACEMENTS, make_training_set
from nmr_lite.data.datasets import DATA_SMALL_SETS, REAL_DEFAULT, REAL_SETS, SETS, make_data_small, make_real_data
from nmr_lite.mesh.checks import MeshError, Note, RefinementError
from nmr_lite.mesh.io import STL_NOTE, check_output_path, load_mesh, save_mesh
from nmr_lite.baselines.subdivision import SCHEMES
from nmr_lite.rules.layer import RULES
from nmr_lite.training.train import TrainingError, train
from nmr_lite.training.config import TrainConfig

clock = time.perf_counter
"""The clock of ``nmr-lite refine``'s per-level times, in seconds (a module attribute a test can replace)."""


def read_face_selection(path, n_faces):
    """The faces a ``--select`` file names, one face index a line (blank lines skipped), as a face mask.

    Parameters
    ----------
    path : str or Path
    n_faces : int
        Faces of the mesh the indices refer to.

    Returns
    -------
    (n_faces,) bool array

    Raises
    ------
    nmr_lite.arguments.ArgumentError
        Naming the file and the line: a line that is not an integer, an index out of range, or a file
        that names no face; OSError for a file that cannot be read.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> path = Path(tempfile.mkdtemp()) / "faces.txt"
    >>> _ = path.write_text("0\\n2\\n")
    >>> read_face_selection(path, 4).tolist()
    [True, False, True, False]
    >>> _ = path.write_text("0\\n7\\n")
    >>> read_face_selection(path, 4)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    nmr_lite.arguments.ArgumentError: .../faces.txt:2: face 7 is out of range 0..3 (the mesh has 4 faces)
    """
    path = check_path("--select", path)
    mask = np.zeros(n_faces, dtype=bool)
    for number, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
        text = line.strip()
        if not text:
            continue
        try:
            face = int(text)
        except ValueError:
            raise ArgumentError(f"{path}:{number}: {text[:40]!r} is not a face index (one integer a line)") from None
        if not 0 <= face < n_faces:
            raise ArgumentError(f"{path}:{number}: face {face} is out of range 0..{n_faces - 1} "
                                f"(the mesh has {n_faces} faces)")
        mask[face] = True
    if not mask.any():
        raise ArgumentError(f"{path}: names no face (one face index a line)")
    return mask


def _refine_command(args):
    """``nmr-lite refine``: refine one mesh file with a network or a classic scheme and write it.

    Everything that can be checked before the work is checked first: the
    levels, the output names (suffix, writable folder, not the input, not an
    existing file unless ``--overwrite``), the device, the checkpoint, the
    mesh and the memory the levels need.
    """
    check_int("--levels", args.levels, minimum=1)
    if args.budget is not None:
        check_int("--budget", args.budget, minimum=1)
    if args.select is not None and not check_path("--select", args.select).is_file():
        raise ArgumentError(f"{args.select}: no such file (--select takes a file of face indices, one a line)")
    output = check_output_path(args.output, inputs=[args.input])  # as typed: "out/" is named a folder
    # no name past level 32: a level of more than 2^62 faces is refused before any work (check_refinement_size)
    outputs = [output.with_name(f"{output.stem}_L{l}{output.suffix}") for l in range(1, min(args.levels, 32) + 1)
               if args.all_levels]
    written = [output, *outputs]
    for path in written[1:]:
        check_output_path(path, inputs=[args.input])
    existing = [path for path in written if path.exists()]
    if existing and not args.overwrite:
        raise MeshError(f"{existing[0]}: already exists"
                        f"{f' (and {len(existing) - 1} more of the outputs)' if len(existing) > 1 else ''}; "
                        f"pass --overwrite to replace it")
    if args.method == "nmr":
        check_device("--device", args.device)
        kind = args.input_kind or DEFAULT_INPUT
        model = load_checkpoint(args.checkpoint or INPUT_KINDS[kind][0], args.device, args.rules)
        made_for = MADE_FOR.get(model.name)
        label = (f"{model.name}{f', for {made_for} inputs' if made_for else ''}, "
                 f"rules: {', '.join(getattr(model, 'rules', ())) or 'none (as published)'}")
        if args.checkpoint is None and args.input_kind is None:
            others = "; ".join(f"--input {other} picks {name}, for inputs with {vertices}"
                               for other, (name, vertices, _) in INPUT_KINDS.items() if other != kind)
            print(f"note: {model.name} is for {kind} inputs ({INPUT_KINDS[kind][1]}); {others}")
    else:
        given = [flag for flag, value in (("--checkpoint", args.checkpoint), ("--input", args.input_kind),
                                          ("--rules", None if args.rules == "all" else args.rules)) if value]
        if given:
            raise ArgumentError(f"{' and '.join(given)} appl{'y' if len(given) > 1 else 'ies'} to --method nmr (a "
                                f"network), not to {args.method}")
        label = args.method
    V, F = load_mesh(args.input, validate=False)  # iter_refine validates: boundaries only for the classic schemes
    where = args.budget if args.select is None else read_face_selection(args.select, len(F))
    levels = iter_refine(V, F, args.levels, model=model if args.method == "nmr" else None, device=args.device,
                         name=str(args.input), force=args.force, method=args.method, where=where,
                         rules=args.rules if args.method == "nmr" else "all")
    start = clock()
    for l, (Vl, Fl) in enumerate(levels, 1):
        print(f"level {l}: {len(Fl)} faces, {len(Vl)} vertices, {clock() - start:.3f} s ({label})")
        if args.all_levels:
            save_mesh(outputs[l - 1], Vl, Fl, overwrite=args.overwrite)
        start = clock()
    save_mesh(output, Vl, Fl, overwrite=args.overwrite)  # without --overwrite: of two runs racing for it, one writes
    if output.suffix.lower() == ".stl":
        print(f"note: {STL_NOTE}")
    print(f"wrote {output}" + (f" and {outputs[0].name} .. {outputs[-1].name}" if args.all_levels else ""))


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line and exit status 2.

    Examples
    --------
    >>> import contextlib, io
    >>> parser = OneLineParser(prog="nmr-lite refine")
    >>> _ = parser.add_argument("--levels", type=int)
    >>> with contextlib.redirect_stderr(io.StringIO()) as err, contextlib.suppress(SystemExit):
    ...     parser.parse_args(["--levels", "1.5"])
    >>> print(err.getvalue(), end="")
    nmr-lite refine: error: argument --levels: invalid int value: '1.5' (nmr-lite refine --help lists the flags)
    """

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} ({self.prog} --help lists the flags)\n")


class DefaultsHelpFormatter(argparse.HelpFormatter):
    """Every flag's help line ends in its default (``off`` for an unset switch, ``none`` for no value).

    A help text that states its default itself is left as it is.

    Examples
    --------
    >>> parser = argparse.ArgumentParser(formatter_class=DefaultsHelpFormatter)
    >>> _ = parser.add_argument("--levels", type=int, default=3, help="levels to refine")
    >>> "levels to refine (default: 3)" in parser.format_help()
    True
    """

    def _get_help_string(self, action):
        text = action.help or ""
        if not action.option_strings or action.required or "default" in text or action.default is argparse.SUPPRESS:
            return text
        shown = "off" if action.default is False else "none" if action.default in (None, "") else "%(default)s"
        return f"{text} (default: {shown})"


def add_config_arguments(parser, config_class):
    """One ``--flag`` per field of a settings dataclass, from the field's type, default and metadata.

    A field whose metadata has ``"options"`` (a dict of keyword -> help) is a
    dict of keyword arguments: each keyword becomes its own flag (a string,
    stored as ``FIELD.KEY``), left out of the dict when not given; its
    ``"flags"`` (the same kind of dict) become on/off flags, ``True`` when
    given. Underscores in names become dashes in flags.

    :func:`build_parser` calls it for ``nmr-lite train`` and ``nmr-lite
    ablations``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
    config_class : dataclass type
        E.g. :class:`nmr_lite.training.config.TrainConfig`; every field needs a default.

    Examples
    --------
    >>> parser = argparse.ArgumentParser()
    >>> add_config_arguments(parser, TrainConfig)
    >>> args = parser.parse_args(["--epochs", "1", "--batch-meshes", "2", "--aggregation", "max", "--boundary"])
    >>> args.epochs, args.batch_meshes, getattr(args, "model_kwargs.aggregation"), args.lr
    (1, 2, 'max', 0.002)
    >>> getattr(args, "model_kwargs.boundary")
    True
    """
    for f in fields(config_class):
        if "options" in f.metadata:
            for key, (kind, help_text) in f.metadata["options"].items():
                parser.add_argument(f"--{key.replace('_', '-')}", dest=f"{f.name}.{key}", metavar=key.upper(),
                                    type=kind, help=help_text)
            for key, help_text in f.metadata.get("flags", {}).items():
                parser.add_argument(f"--{key.replace('_', '-')}", dest=f"{f.name}.{key}", action="store_const",
                                    const=True, help=help_text)
            continue
        default = f.default if f.default is not MISSING else f.default_factory()
        parser.add_argument(f"--{f.name.replace('_', '-')}", type=f.metadata.get("type", type(default)),
                            default=default, choices=f.metadata.get("choices"), help=f.metadata.get("help", ""))


def config_from_arguments(args, config_class):
    """The dataclass that :func:`add_config_arguments`' flags describe, from parsed arguments.

    ``nmr-lite train`` and ``nmr-lite ablations`` call it.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed by a parser that :func:`add_config_arguments` filled.
    config_class : dataclass type

    Returns
    -------
    config_class instance
        Option keywords not given on the command line are left out of their dict.

    Examples
    --------
    >>> args = build_parser().parse_args(["train", "pairs", "-o", "run", "--epochs", "1", "--aggregation", "max"])
    >>> config = config_from_arguments(args, TrainConfig)
    >>> config.epochs, config.model_kwargs, config.levels
    (1, {'aggregation': 'max'}, 3)
    """
    values = {}
    for f in fields(config_class):
        if "options" in f.metadata:
            values[f.name] = {key: getattr(args, f"{f.name}.{key}")
                              for key in (*f.metadata["options"], *f.metadata.get("flags", {}))
                              if getattr(args, f"{f.name}.{key}") is not None}
        else:
            values[f.name] = getattr(args, f.name)
    return config_class(**values)


def _train_command(args):
    """``nmr-lite train``: build the config from parsed arguments, train, print where things went."""
    config = config_from_arguments(args, TrainConfig)
    result = train(config, args.data_dir, args.val, args.output, resume=args.resume, overwrite=args.overwrite)
    if int(os.environ.get("RANK", 0)) == 0:
        early = " (stopped early: no improvement for --patience epochs)" if len(result.history) < config.epochs else ""
        print(f"best epoch {result.best_epoch} of {len(result.history)} run, {config.epochs} configured{early}: "
              f"loss {result.best_loss:.6g}; wrote {result.run_dir}/best.pt, last.pt, history.csv")


def _eval_command(args):
    """``nmr-lite eval``: run the benchmark and print the tables."""
    check_device("--device", args.device, used=any(str(m) not in SCHEMES for m in args.methods))
    check_int("--samples", args.samples, minimum=1)
    for level in args.levels:
        check_int("--levels", level, minimum=1)
    result = run_benchmark(args.data_dir, args.methods, args.levels, args.output, n_samples=args.samples,
                           device=args.device, seed=args.seed, overwrite=args.overwrite, rules=args.rules)
    for table in result.tables.values():
        print(table)
    print("wrote " + ", ".join(str(p) for p in result.files))


def _make_data_command(args):
    """``nmr-lite make-data``: the built-in dataset, pairs from the user's own fine mesh, or the real-mesh dataset."""
    start = time.perf_counter()
    if not args.source and (args.styles or args.test_faces or args.split):
        raise ArgumentError("--styles, --test-faces and --split apply to the real-mesh dataset (--source) only")
    parts = REAL_SETS if args.source else SETS
    wrong = [name for name in args.only or () if name not in parts]
    if wrong:
        raise ArgumentError(f"--only {' '.join(wrong)}: not a part of this dataset; choose from {', '.join(parts)}")
    for flag, value in (("--pairs", args.pairs), ("--faces", args.faces), ("--test-faces", args.test_faces),
                        ("--levels", args.levels), ("--workers", args.workers)):
        if value is not None:
            check_int(flag, value, minimum=1)
    if args.from_mesh:
        paths = make_training_set(args.from_mesh, args.out, n_pairs=10 if args.pairs is None else args.pairs, n_faces=args.faces,
                                  levels=args.levels, seed=args.seed, method=args.method, overwrite=args.overwrite,
                                  placement=args.placement or "surface")
        print(f"wrote {len(paths)} training pairs ({args.method}) to {args.out} in {time.perf_counter() - start:.1f} s")
        return
    if args.method != "ssp":
        raise ArgumentError("--method project applies to --from-mesh only; the datasets use SSP")
    if args.source:
        counts, skipped = make_real_data(args.out, args.source, n_faces=args.faces, test_faces=args.test_faces or 800,
                                         pairs=2 if args.pairs is None else args.pairs, levels=args.levels,
                                         placements=args.placement or PLACEMENTS, styles=args.styles or COARSE_STYLES,
                                         sets=args.only or REAL_DEFAULT, split=args.split, workers=args.workers,
                                         seed=args.seed, overwrite=args.overwrite)
        for where, why in skipped:
            print(f"skipped {where}: {why}")
        listed = " and ".join(f"{part}.csv" for part in REAL_SETS if part in (args.only or REAL_DEFAULT))
        print(f"skipped {len(skipped)}; listed with the meshes used in {args.out}/{listed}")
    else:
        if args.placement:
            raise ArgumentError("--placement applies to --from-mesh and --source; the built-in dataset's pairs lie on "
                                "the surface")
        counts = make_data_small(args.out, n_faces=args.faces, levels=args.levels, sets=args.only or DATA_SMALL_SETS,
                                 workers=args.workers, seed=args.seed, overwrite=args.overwrite)
    print(f"wrote {counts} to {args.out} in {time.perf_counter() - start:.1f} s")


def _ablations_command(args):
    """``nmr-lite ablations``: train and score the variants of Tables 5-7."""
    base = config_from_arguments(args, TrainConfig)
    base.check()
    check_int("--eval-level", args.eval_level, minimum=1)
    check_int("--samples", args.samples, minimum=1)
    markdown = run_ablations(args.data_dir, args.val, args.test, args.output, base, tables=args.tables,
                             eval_level=args.eval_level, n_samples=args.samples)
    print("\n".join(markdown.values()))


def build_parser():
    """The argument parser of ``nmr-lite``: sub-commands refine, train, eval, make-data and ablations.

    Each sub-command stores its adapter in ``func``; ``ablations`` defaults to
    :data:`nmr_lite.training.ablations.SHORT_SCHEDULE` instead of the paper's 500 epochs.
    :func:`main` calls it.

    Returns
    -------
    argparse.ArgumentParser

    Examples
    --------
    >>> args = build_parser().parse_args(["refine", "in.obj", "-o", "out.obj"])
    >>> args.command, args.levels, args.method, args.input_kind, args.checkpoint
    ('refine', 3, 'nmr', None, None)
    >>> build_parser().parse_args(["ablations", "pairs", "--test", "bench", "-o", "run"]).epochs
    60
    """
    parser = OneLineParser(prog="nmr-lite", description="Neural mesh refinement, small and readable.")
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser = functools.partial(sub.add_parser, formatter_class=DefaultsHelpFormatter)  # every sub-command's

    p = sub.add_parser("refine", help="refine a triangle mesh, closed or open, with a network or a classic scheme")
    p.add_argument("input", help="OBJ/PLY/STL/OFF mesh")
    p.add_argument("-o", "--output", required=True, help="where to write the finest level")
    p.add_argument("--levels", type=int, default=3, help="subdivision levels: each splits every face in four")
    p.add_argument("--method", default="nmr", choices=["nmr", *SCHEMES],
                   help="nmr (the network of --input or --checkpoint) or a classic scheme")
    model = p.add_mutually_exclusive_group()
    model.add_argument("--input", dest="input_kind", choices=list(INPUT_KINDS),
                       help="how the coarse mesh was made, which picks the shipped network: "
                            + "; ".join(f"{kind} ({name}): {vertices} ({makers})"
                                        for kind, (name, vertices, makers) in INPUT_KINDS.items())
                            + f" (default: {DEFAULT_INPUT})")
    model.add_argument("--checkpoint", help=f"a checkpoint file or shipped name ({', '.join(PRETRAINED)}) instead of "
                                            "--input's network")
    p.add_argument("--device", default="cpu", choices=["cpu", "cuda"], help="where the network runs")
    p.add_argument("--rules", default="all", metavar="RULES",
                   help="the project's rules on top of the network: all (every rule the checkpoint records), none (the "
                        f"network as published), or names joined by commas ({', '.join(RULES)}); default all")
    adaptive = p.add_mutually_exclusive_group()
    adaptive.add_argument("--budget", type=int, metavar="FACES",
                          help="refine adaptively to at most FACES faces, where the surface bends most (default: every face)")
    adaptive.add_argument("--select", metavar="FACES_FILE",
                          help="refine adaptively inside the faces FACES_FILE names, one 0-based face index a line (default: every face)")
    p.add_argument("--all-levels", action="store_true", help="also write OUTPUT_L1 .. OUTPUT_LN")
    p.add_argument("--force", action="store_true", help="refine even if the levels need more memory than is available")
    p.add_argument("--overwrite", action="store_true", help="replace output files that already exist")
    p.set_defaults(func=_refine_command)

    p = sub.add_parser("train", help="train NMR (or the neural subdivision baseline) on a folder of training pairs")
    p.add_argument("data_dir", nargs="+", help="folder(s) of .npz training pairs, or .npz files")
    p.add_argument("--val", nargs="+", help="folder(s) of .npz validation pairs, or files (best.pt keeps the lowest "
                                            "validation loss)")
    p.add_argument("-o", "--output", required=True, help="run folder: best.pt, last.pt, resume.pt, history.csv/json")
    p.add_argument("--resume", action="store_true", help="continue the run in --output from its resume.pt")
    p.add_argument("--overwrite", action="store_true", help="replace the run already in --output")
    add_config_arguments(p, TrainConfig)
    p.set_defaults(func=_train_command)

    p = sub.add_parser("eval", help="Table-2-style benchmark: refine NAME_coarse.* meshes, score against NAME_gt.*")
    p.add_argument("data_dir", help="folder of NAME_coarse.* / NAME_gt.* mesh pairs")
    p.add_argument("--methods", nargs="+", required=True,
                   help=f"classic schemes ({', '.join(SCHEMES)}) and/or NMR checkpoints (file or shipped name)")
    p.add_argument("--levels", nargs="+", type=int, default=[3], help="levels to score, e.g. 1 2 3 4")
    p.add_argument("-o", "--output", required=True, help="folder for the tables, CSVs and plots")
    p.add_argument("--samples", type=int, default=100_000, help="surface samples per mesh for the metrics")
    p.add_argument("--seed", type=int, default=0, help="sampling seed")
    p.add_argument("--device", default="cpu", choices=["cpu", "cuda"], help="where the networks run")
    p.add_argument("--rules", default="all", metavar="RULES",
                   help="the project's rules on top of the network: all (every rule the checkpoint records), none (the "
                        f"network as published), or names joined by commas ({', '.join(RULES)}); default all")
    p.add_argument("--overwrite", action="store_true", help="replace an earlier evaluation in --output")
    p.set_defaults(func=_eval_command)

    p = sub.add_parser("make-data", help="make training pairs with SSP: the built-in fish dataset, from your own fine "
                                         "mesh, or from installed real meshes")
    p.add_argument("out", help="output folder (e.g. data_small)")
    source = p.add_mutually_exclusive_group()
    source.add_argument("--from-mesh", help="a closed fine mesh of yours: write --pairs random decimations of it to "
                                            "OUT")
    source.add_argument("--source", action="append", metavar="PATH",
                        help="a folder or .tar.gz of real meshes (e.g. /usr/share/doc/libcgal-dev/data.tar.gz of "
                             "libcgal-demo; repeatable): make the real-mesh dataset of nmr_lite/data/real_split.csv")
    p.add_argument("--split", help="with --source: a split table of your own (CSV laid out as nmr_lite/data/real_split.csv)")
    p.add_argument("--pairs", type=int, help="pairs to make with --from-mesh (default 10); decimations per training "
                                             "and validation mesh of real_pairs with --source (default 2; "
                                             "real_subset_pairs: nmr_lite.data.datasets.REAL_SUBSET_PAIRS)")
    p.add_argument("--faces", type=int, default=500, help="coarse face count (pairs spread it by +-10%%, the fish set and "
                                                          "the real pairs by +-20%%)")
    p.add_argument("--test-faces", type=int, help="coarse face count of the real test inputs (default 800)")
    p.add_argument("--levels", type=int, default=3, help="subdivision levels of the ground truth")
    p.add_argument("--seed", type=int, default=0, help="seed of the decimations")
    p.add_argument("--method", default="ssp", choices=["ssp", "project"], help="ground truth by the SSP map or by closest points")
    p.add_argument("--placement", nargs="+", choices=PLACEMENTS,
                   help="where the pairs' coarse vertices sit: on the fine surface, or at the decimation's quadric "
                        "optimum (default: surface with --from-mesh, both with --source)")
    p.add_argument("--styles", nargs="+", choices=COARSE_STYLES,
                   help="decimation styles of the real test (and validation) inputs (default: all)")
    p.add_argument("--workers", type=int, default=2, help="processes for the datasets")
    p.add_argument("--only", nargs="+", choices=[*SETS, *REAL_SETS],
                   help=f"make only these parts: of the built-in dataset ({', '.join(SETS)}) or, with --source, of the "
                        f"real one ({', '.join(REAL_SETS)}); default: of the built-in dataset all but "
                        f"{' and '.join(name for name in SETS if name not in DATA_SMALL_SETS)}, "
                        f"of the real one {' and '.join(REAL_DEFAULT)}")
    p.add_argument("--overwrite", action="store_true", help="replace what is already in OUT")
    p.set_defaults(func=_make_data_command)

    p = sub.add_parser("ablations", help="the paper's Tables 5-7: train every variant, score it, write the tables")
    p.add_argument("data_dir", help="folder of .npz training pairs")
    p.add_argument("--val", help="validation pairs (best.pt of each variant keeps the lowest validation loss)")
    p.add_argument("--test", required=True, help="benchmark folder of NAME_coarse.* / NAME_gt.* meshes")
    p.add_argument("-o", "--output", required=True, help="run folder: a subfolder per variant, the tables")
    p.add_argument("--tables", nargs="+", default=list(TABLES), choices=list(TABLES), help="the tables to make")
    p.add_argument("--eval-level", type=int, default=3, help="the level the variants are scored at")
    p.add_argument("--samples", type=int, default=100_000, help="surface samples per mesh for the metrics")
    add_config_arguments(p, TrainConfig)
    p.set_defaults(func=_ablations_command, **SHORT_SCHEDULE)
    return parser


def _show_note(message, category, filename, lineno, file=None, line=None):
    """Print a :class:`~nmr_lite.mesh.checks.Note` as one ``note:`` line; any other warning as Python would."""
    if issubclass(category, Note):
        print(f"note: {message}")
    else:
        warnings._showwarnmsg_impl(warnings.WarningMessage(message, category, filename, lineno, file, line))


def main(argv=None):
    """Entry point of the ``nmr-lite`` console script (and of ``python -m nmr_lite.cli``).

    Parameters
    ----------
    argv : list of str, optional
        The arguments after the program name; ``sys.argv[1:]`` if omitted.

    Returns
    -------
    int
        The exit status: 0 on success; 1 for an error the library names
        (invalid mesh, checkpoint, refinement, file or value; out of memory),
        printed to stderr as one ``nmr-lite: error:`` line; 130 when
        interrupted (Ctrl-C), with one line and no traceback at any moment:
        while the package loads the console script's launcher
        (``nmr_lite_cli``) answers it, and the workers of ``make-data``
        ignore it while the parent stops them. Arguments argparse rejects
        (not a number, not a choice, flags that exclude each other) exit
        with status 2 (``SystemExit``) and one ``nmr-lite SUB-COMMAND:
        error:`` line (:class:`OneLineParser`).

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from nmr_lite.mesh.io import save_mesh
    >>> folder = Path(tempfile.mkdtemp())
    >>> save_mesh(folder / "tet.obj", [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]],
    ...           [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    >>> main(["refine", str(folder / "tet.obj"), "-o", str(folder / "out.obj"), "--method", "loop", "--levels", "1"])
    ... # doctest: +ELLIPSIS
    level 1: 16 faces, 10 vertices, ... s (loop)
    wrote .../out.obj
    0
    >>> main(["refine", str(folder / "missing.obj"), "-o", str(folder / "out.obj"), "--method", "loop"])
    1
    """
    try:
        args = build_parser().parse_args(argv)
        with warnings.catch_warnings():
            warnings.simplefilter("always", Note)
            warnings.showwarning = _show_note
            args.func(args)
    except (MeshError, CheckpointError, RefinementError, TrainingError, OSError, ValueError) as exc:
        print(f"nmr-lite: error: {exc}", file=sys.stderr)
        return 1
    except MemoryError:
        print(f"nmr-lite: error: out of memory in {args.command}; ask for fewer levels or a smaller input",
              file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("nmr-lite: interrupted; files already written are complete, nothing is half-written", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
