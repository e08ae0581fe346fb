"""Classic subdivision schemes on the midpoint topology (the baselines of Sec. 5).

Every scheme returns the same connectivity as :func:`nmr_lite.topology.midpoint_subdivide`
(old vertices first, new vertex ``nV + e`` on edge ``e``) and differs only in
where it puts the vertices.
"""

import numpy as np

from nmr_lite.topology import midpoint_subdivide


def midpoint(V, F):
    """One level of midpoint subdivision: the topology update alone.

    Parameters
    ----------
    V : (nV, 3) float array
    F : (nF, 3) int array

    Returns
    -------
    V1 : (nV + nE, 3) float array
    F1 : (4 nF, 3) int64 array
    """
    V1, F1, _ = midpoint_subdivide(V, F)
    return V1, F1


SCHEMES = {"midpoint": midpoint}
"""Classic schemes by name: ``name -> function(V, F) -> (V1, F1)`` for one level."""


def iter_subdivide(V, F, levels, method="midpoint"):
    """Apply a classic scheme ``levels`` times, yielding every level.

    Parameters
    ----------
    V : (nV, 3) float array
    F : (nF, 3) int array
    levels : int
    method : str
        A key of :data:`SCHEMES`.

    Yields
    ------
    (V_l, F_l)
        Levels 1..levels, float64 positions and int64 faces.
    """
    if method not in SCHEMES:
        raise ValueError(f"unknown subdivision method {method!r}; choose one of {sorted(SCHEMES)}")
    V, F = np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64)
    for _ in range(levels):
        V, F = SCHEMES[method](V, F)
        yield V, F


def subdivide(V, F, levels, method="midpoint"):
    """Apply a classic scheme ``levels`` times; the list of :func:`iter_subdivide`."""
    return list(iter_subdivide(V, F, levels, method))
