"""nmr_lite: neural mesh refinement (Zhu, Gao, Yu, Liao, FITEE 2025), small and readable."""

from nmr_lite.api import load_checkpoint, refine
from nmr_lite.mesh import MeshError, load_mesh, save_mesh, validate_mesh

__version__ = "0.1.0"

__all__ = ["MeshError", "load_checkpoint", "load_mesh", "refine", "save_mesh", "validate_mesh", "__version__"]
