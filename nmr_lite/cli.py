"""The ``nmr-lite`` command line."""

import argparse
import sys
import time
from pathlib import Path

import torch

from nmr_lite.api import DEFAULT_MODEL, PRETRAINED, iter_refine, load_checkpoint
from nmr_lite.benchmark import eval_command
from nmr_lite.loss import LOSSES
from nmr_lite.mesh import MeshError, load_mesh, save_mesh
from nmr_lite.ssp import make_data_command
from nmr_lite.subdivision import SCHEMES, iter_subdivide
from nmr_lite.train import MODELS, TrainConfig, train_command


def _refine(args):
    V, F = load_mesh(args.input)
    if args.method == "nmr":
        model = load_checkpoint(args.checkpoint, args.device)
        levels = iter_refine(V, F, args.levels, model=model, device=args.device, name=str(args.input))
    else:
        levels = iter_subdivide(V, F, args.levels, args.method)
    output = Path(args.output)
    output.parent.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    for l, (Vl, Fl) in enumerate(levels, 1):
        print(f"level {l}: {len(Fl)} faces, {len(Vl)} vertices, {time.perf_counter() - start:.3f} s ({args.method})")
        if args.all_levels:
            save_mesh(output.with_name(f"{output.stem}_L{l}{output.suffix}"), Vl, Fl)
        start = time.perf_counter()
    save_mesh(output, Vl, Fl)
    print(f"wrote {output}")


def build_parser():
    """The argument parser of ``nmr-lite`` (sub-commands register themselves here)."""
    parser = argparse.ArgumentParser(prog="nmr-lite", description="Neural mesh refinement, small and readable.")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("refine", help="refine a closed triangle mesh")
    p.add_argument("input", help="OBJ/PLY/STL/OFF mesh")
    p.add_argument("-o", "--output", required=True, help="where to write the finest level")
    p.add_argument("--levels", type=int, default=3)
    p.add_argument("--method", default="nmr", choices=["nmr", *SCHEMES])
    p.add_argument("--checkpoint", default=DEFAULT_MODEL,
                   help=f"checkpoint file or shipped name ({', '.join(PRETRAINED)}; default {DEFAULT_MODEL})")
    p.add_argument("--device", default="cpu", choices=["cpu", "cuda"])
    p.add_argument("--all-levels", action="store_true", help="also write OUTPUT_L1 .. OUTPUT_LN")
    p.set_defaults(func=_refine)
    d = TrainConfig()
    p = sub.add_parser("train", help="train NMR (or the neural subdivision baseline) on a folder of training pairs")
    p.add_argument("data_dir", help="folder of .npz training pairs")
    p.add_argument("--val", help="folder of .npz validation pairs (best.pt keeps the lowest validation loss)")
    p.add_argument("-o", "--output", required=True, help="run folder: best.pt, last.pt, resume.pt, history.csv/json")
    p.add_argument("--model", default=d.model, choices=MODELS, help="nmr, or ns (neural subdivision)")
    p.add_argument("--features", help="vertex features, e.g. p, p+l1, p+l1+l2 (the model's default if omitted)")
    p.add_argument("--aggregation", help="attention, average, max or concat (the model's default if omitted)")
    p.add_argument("--attention-input", help="v_j (the paper's eq. 7) or centre_l2 (the released code's)")
    p.add_argument("--epochs", type=int, default=d.epochs)
    p.add_argument("--lr", type=float, default=d.lr)
    p.add_argument("--step", type=int, default=d.step, help="epochs between learning-rate decays")
    p.add_argument("--gamma", type=float, default=d.gamma, help="learning-rate decay factor")
    p.add_argument("--levels", type=int, default=d.levels, help="refinement levels trained (deep supervision)")
    p.add_argument("--loss", default=d.loss, choices=sorted(LOSSES))
    p.add_argument("--batch-meshes", type=int, default=d.batch_meshes, help="meshes joined into one step")
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--device", default=d.device, choices=["cpu", "cuda"])
    p.add_argument("--resume", action="store_true", help="continue the run in --output from its resume.pt")
    p.set_defaults(func=train_command)
    p = sub.add_parser("eval", help="Table-2-style benchmark: refine NAME_coarse.* meshes, score against NAME_gt.*")
    p.add_argument("data_dir", help="folder of NAME_coarse.* / NAME_gt.* mesh pairs")
    p.add_argument("--methods", nargs="+", required=True,
                   help=f"classic schemes ({', '.join(SCHEMES)}) and/or NMR checkpoints (file or shipped name)")
    p.add_argument("--levels", nargs="+", type=int, default=[3], help="levels to score, e.g. 1 2 3 4")
    p.add_argument("-o", "--output", required=True, help="folder for the tables, CSVs and plots")
    p.add_argument("--samples", type=int, default=100_000, help="surface samples per mesh for the metrics")
    p.add_argument("--seed", type=int, default=0, help="sampling seed")
    p.add_argument("--device", default="cpu", choices=["cpu", "cuda"])
    p.set_defaults(func=eval_command)
    p = sub.add_parser("make-data", help="make training pairs with SSP: the built-in fish dataset, or from your own fine mesh")
    p.add_argument("out", help="output folder (e.g. data_small)")
    p.add_argument("--from-mesh", help="a closed fine mesh of yours: write --pairs random decimations of it to OUT")
    p.add_argument("--pairs", type=int, default=10, help="pairs to make with --from-mesh")
    p.add_argument("--faces", type=int, default=500, help="coarse face count (pairs spread it by +-10%%, the fish set by +-20%%)")
    p.add_argument("--levels", type=int, default=3, help="subdivision levels of the ground truth")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--method", default="ssp", choices=["ssp", "project"], help="ground truth by the SSP map or by closest points")
    p.add_argument("--workers", type=int, default=2, help="processes for the built-in dataset")
    p.set_defaults(func=make_data_command)
    return parser


def main(argv=None):
    """Entry point of the ``nmr-lite`` console script."""
    args = build_parser().parse_args(argv)
    if getattr(args, "device", "cpu") == "cuda" and not torch.cuda.is_available():
        print("nmr-lite: --device cuda asked for, but torch sees no GPU", file=sys.stderr)
        return 2
    try:
        args.func(args)
    except (MeshError, OSError, ValueError) as exc:
        print(f"nmr-lite: error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
