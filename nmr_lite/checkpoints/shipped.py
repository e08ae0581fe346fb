"""Where checkpoints lie: the models shipped in ``nmr_lite/weights``, by name, and the authors' released files."""

import os
from importlib import resources
from pathlib import Path

from nmr_lite.checkpoints.files import CheckpointError

PRETRAINED = {"nmr-fish": "nmr-fish.pt", "ns-fish": "ns-fish.pt", "nmr-part": "nmr-part.pt", "nmr-mix": "nmr-mix.pt",
              "nmr-open": "nmr-open.pt", "nmr-real": "nmr-real.pt", "nmr-subset": "nmr-subset.pt"}
"""Shipped model name -> file in ``nmr_lite/weights``; what each was trained on: ``docs/results.md``."""

INPUT_KINDS = {
    "decimated": ("nmr-real", "vertices off the surface, where a quadric decimator puts them",
                  "qslim, MeshLab's quadric edge collapse, Blender's Decimate, trimesh; the choice when unsure"),
    "sampled": ("nmr-open", "vertices on the fine surface", "SSP, a remesher, a scan, a CAD export"),
    "subset": ("nmr-subset", "vertices a subset of the fine mesh's, where they were",
               "a decimator that keeps vertices: MeshLab's quadric edge collapse without optimal placement, "
               "vertex removal"),
}
"""How the coarse mesh was made -> (the shipped model for it, where its vertices are, what makes it).

``nmr-lite refine --input KIND`` picks the model.

Why these three: ``docs/results.md``, "Which model for which input"."""

DEFAULT_INPUT = "decimated"
"""The input kind assumed when none is given: its model never loses much to midpoint subdivision on either kind."""

DEFAULT_MODEL = INPUT_KINDS[DEFAULT_INPUT][0]
"""What :func:`nmr_lite.api.refine` and ``nmr-lite refine`` use when no model is given."""

MADE_FOR = {"nmr-fish": "sampled", "ns-fish": "sampled", "nmr-part": "sampled", "nmr-mix": "sampled",
            "nmr-open": "sampled", "nmr-real": "decimated", "nmr-subset": "subset"}
"""Shipped model name -> the input kind (a key of :data:`INPUT_KINDS`) its training pairs had."""

AUTHORS_RELEASE_ENV = "NMR_LITE_AUTHORS_RELEASE"
"""The environment variable naming a copy of the authors' release (``docs/reference.md``, "The authors' files")."""

_AUTHORS_FALLBACK = Path(__file__).resolve().parents[3] / "shared" / "reference" / "official_nmr"


def authors_release():
    """The folder (Path) of the authors' released ``ckpt/``, ``meshes/`` and ``outputs/``, or None.

    :data:`AUTHORS_RELEASE_ENV` names it; unset, ``../shared/reference/official_nmr`` beside the
    repository is taken if it exists. Raises :class:`CheckpointError` if the variable names no folder.

    Examples
    --------
    >>> folder = authors_release()
    >>> folder is None or (folder / "ckpt").is_dir()
    True
    """
    value = os.environ.get(AUTHORS_RELEASE_ENV)
    if value:
        folder = Path(value)
        if not folder.is_dir():
            raise CheckpointError(f"{AUTHORS_RELEASE_ENV}={value}: no such folder")  # a typo is not "absent"
        return folder
    return _AUTHORS_FALLBACK if _AUTHORS_FALLBACK.is_dir() else None


def checkpoint_path(path_or_name):
    """The file (Path) behind ``path_or_name``: a key of :data:`PRETRAINED` or a path (str or Path).

    Raises :class:`CheckpointError` if it is neither a shipped name nor an existing file.

    Examples
    --------
    >>> checkpoint_path("nmr-fish").name
    'nmr-fish.pt'
    """
    if str(path_or_name) in PRETRAINED:
        return Path(str(resources.files("nmr_lite") / "weights" / PRETRAINED[str(path_or_name)]))
    path = Path(path_or_name)
    if not path.is_file():
        raise CheckpointError(f"{path_or_name}: no such checkpoint file (shipped models: {', '.join(sorted(PRETRAINED))})")
    return path
