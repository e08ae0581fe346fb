"""nmr_lite: neural mesh refinement (Zhu, Gao, Yu, Liao, FITEE 2025), small and readable."""

from importlib.metadata import version

from nmr_lite.api import iter_refine, refine
from nmr_lite.checkpoints.format import load_checkpoint
from nmr_lite.mesh.checks import MeshError, validate_mesh
from nmr_lite.mesh.io import load_mesh, save_mesh

__version__ = version("nmr_lite")

__all__ = ["MeshError", "iter_refine", "load_checkpoint", "load_mesh", "refine", "save_mesh", "validate_mesh", "__version__"]
