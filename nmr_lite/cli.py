"""The ``nmr-lite`` command line."""

import argparse
import sys
import time
from pathlib import Path

import torch

from nmr_lite.api import PRETRAINED, iter_refine, load_checkpoint
from nmr_lite.mesh import MeshError, load_mesh, save_mesh
from nmr_lite.subdivision import SCHEMES, iter_subdivide


def _refine(args):
    V, F = load_mesh(args.input)
    if args.method == "nmr":
        checkpoint = args.checkpoint or (next(iter(PRETRAINED)) if PRETRAINED else None)
        if checkpoint is None:
            raise ValueError("--method nmr needs --checkpoint PATH (no default model is shipped yet)")
        model = load_checkpoint(checkpoint, args.device)
        levels = iter_refine(V, F, args.levels, model=model, device=args.device, name=str(args.input))
    else:
        levels = iter_subdivide(V, F, args.levels, args.method)
    output = Path(args.output)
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
    p.add_argument("--checkpoint", help=f"checkpoint file or shipped name ({', '.join(PRETRAINED) or 'none yet'})")
    p.add_argument("--device", default="cpu", choices=["cpu", "cuda"])
    p.add_argument("--all-levels", action="store_true", help="also write OUTPUT_L1 .. OUTPUT_LN")
    p.set_defaults(func=_refine)
    # further sub-commands (eval, make-data, train) add their parsers here
    return parser


def main(argv=None):
    """Entry point of the ``nmr-lite`` console script."""
    args = build_parser().parse_args(argv)
    if getattr(args, "device", "cpu") == "cuda" and not torch.cuda.is_available():
        print("nmr-lite: --device cuda asked for, but torch sees no GPU", file=sys.stderr)
        return 2
    try:
        args.func(args)
    except (MeshError, FileNotFoundError, ValueError) as exc:
        print(f"nmr-lite: error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
