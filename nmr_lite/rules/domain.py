"""The domain a trained filter has seen, and what it does outside it (thin triangles, planes, extrapolation).

An NMR filter is trained on one-rings of smooth, isotropically meshed
surfaces. CAD meshes hand it inputs of another kind: slivers 1,000 times
longer than wide, and planar faces whose neighbourhoods are exactly flat.
:class:`FilterDomain` records the inputs a network was trained on (the
largest value of each input column, the thinnest and the flattest one-ring);
:func:`extend_filter` evaluates the filter inside that domain, bit for bit,
and extends it outside by three rules; a fourth, in :mod:`nmr_lite.rules.cad`,
keeps to the flat faces and ruled strips of a CAD part, which the coarse
mesh shows and no one-ring does:

1. a one-ring thinner than any in training is stretched across its long edge
   to the thinnest width, and its residual squeezed back: offsets across a
   sliver scale with its width, not with ``s`` of eq. 10 (its length);
2. input values beyond the largest seen are clipped, and the residual is
   divided by how far outside they were: the filter does not extrapolate;
3. where the new vertex's one-ring is flatter than any seen (the positions
   of its half-flaps, not their Laplacians, which reach past the two faces
   the vertex was inserted in; on a boundary edge, its one face, the
   Laplacians too), the normal residual is faded out, to exactly 0 below
   half that flatness (so that rounding-level departures from a plane are
   not amplified from level to level): a new vertex inside a planar face
   gets no normal offset;
4. a new vertex on a flat face of a CAD part keeps to it, and one on a
   faceted cylinder or cone to its rulings
   (:func:`nmr_lite.rules.cad.keep_to_pieces`).
   Rules 1-3 act on the filter's input and residual in the local frame;
   rule 4 on the offset in world coordinates, with the coarse mesh's faces.

What each rule fixes, with the measurements: ``docs/reference.md``, "Thin
triangles and planar neighbourhoods"; ``benchmarks/bench_thin.py`` prints
them. The functions take the half-flap input of
:func:`nmr_lite.nmr.descriptor.ring_input` and its width ``D`` (33 for
``p+l1+l2``): every 3-vector of it is a position or Laplacian in the frame of
eqs. 2-4, divided by ``s``.
"""

from typing import NamedTuple

import numpy as np
import torch

DOMAIN_FLOOR = 1e-9
"""The smallest ``thinnest`` a domain holds (a training one-ring collinear to rounding still
leaves rule 1 a threshold), and the smallest ``flattest`` of neural subdivision's half-flap rule."""

PLANAR_TOLERANCE = 1e-6
"""The smallest ``flattest`` a domain holds: a one-ring whose positions leave its plane by less
than this (units of ``s``) is planar, whatever the training meshes held. A CAD part read from a
float32 file keeps its planes (the CAD test set rounded to float32 refines as in float64); a
smooth surface is this flat only where it is locally planar, where the normal offset is about 0
(the flattest one-rings of the closed test shapes at level 3: 5.8e-7 on the pretzel, 1.6e-6 to
3.3e-6 on the six others)."""


class FilterDomain(NamedTuple):
    """What a trained filter's input took on its training meshes.

    Recorded by :func:`domain_of` (:func:`nmr_lite.nmr.model.filter_domain` runs
    a network on its training meshes for it); stored in a checkpoint's config
    as a dict of plain floats (``_asdict()``).

    Attributes
    ----------
    bound : tuple of float
        Per input column (the first ``D``; a boundary flag after them is not
        bounded): the largest ``|value|``.
    thinnest : float
        The smallest width of a one-ring: the largest distance of a neighbour
        from the frame's x axis, in units of ``s`` (eqs. 2-4).
    flattest : float
        The smallest, over the inputs, of the :func:`flatness` of an input:
        the largest ``|z|`` of the positions of its one-ring (eqs. 2-4).

    Examples
    --------
    >>> domain = FilterDomain((1.0,) * 9, thinnest=0.03, flattest=1e-3)
    >>> checked_domain(domain._asdict(), 9) == domain
    True
    """

    bound: tuple
    thinnest: float
    flattest: float


def checked_domain(domain, D):
    """A :class:`FilterDomain` from a FilterDomain or a dict, checked for an input of width ``D``.

    :class:`nmr_lite.nmr.model.NMR` checks its ``domain`` with it.

    Raises
    ------
    TypeError, ValueError
        Naming the field that is missing or out of range.

    Examples
    --------
    >>> checked_domain({"bound": [1.0] * 9, "thinnest": 0.03, "flattest": 0.0}, 9)
    Traceback (most recent call last):
    ...
    ValueError: domain.flattest must be a positive finite number, got 0.0
    """
    if isinstance(domain, dict):
        if set(domain) != set(FilterDomain._fields):
            raise ValueError(f"domain must have the fields {list(FilterDomain._fields)}, got {sorted(domain)}")
        domain = FilterDomain(**domain)
    if not isinstance(domain, FilterDomain):
        raise TypeError(f"domain must be a FilterDomain or a dict, got {type(domain).__name__}")
    bound = tuple(float(b) for b in domain.bound)
    if len(bound) != D or not all(np.isfinite(b) and b > 0 for b in bound):
        raise ValueError(f"domain.bound must hold {D} positive finite numbers, got {len(bound)}")
    for name in ("thinnest", "flattest"):
        value = getattr(domain, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or value <= 0:
            raise ValueError(f"domain.{name} must be a positive finite number, got {value!r}")
    return FilterDomain(bound, float(domain.thinnest), float(domain.flattest))


def half_flap_vectors(X, D):
    """The 3-vectors of half-flap inputs: ``(n, 6, D + e) -> (n, 6, D / 3, 3)``, a view.

    For ``k`` feature blocks (``D = 12 k - 3``) vector ``k - 1`` is ``v_j``'s
    position (eq. 2); columns after ``D`` (a boundary flag) are left out.

    Examples
    --------
    >>> half_flap_vectors(torch.zeros(4, 6, 34), 33).shape  # p+l1+l2 and a boundary flag
    torch.Size([4, 6, 11, 3])
    """
    return X[:, :, :D].reshape(len(X), 6, D // 3, 3)


def ring_widths(X, D, used=None):
    """The width of each one-ring across the frame's x axis: ``max_t sqrt(y_t^2 + z_t^2)`` of ``v_j``, (n,).


    Examples
    --------
    >>> X = torch.zeros(1, 6, 9); X[0, :, :3] = torch.tensor([1.0, 0.02, 0.0])  # a sliver along x
    >>> ring_widths(X, 9).tolist()
    [0.019999999552965164]
    """
    width = torch.linalg.vector_norm(half_flap_vectors(X, D)[:, :, (D + 3) // 12 - 1, 1:], dim=-1)
    return (width if used is None else torch.where(used, width, 0)).amax(dim=1)


def flatness(X, D, used=None):
    """How far each input's one-ring leaves its plane, (n,): 0 for a planar one-ring.

    For a full one-ring, the largest ``|z|`` of the positions of ``v_j``,
    ``v_k`` and ``v_l`` of its six half-flaps (eqs. 2-4): they lie in the two
    faces the new vertex was inserted in. The Laplacians are left out, since
    they reach the neighbours of those faces (on a CAD part, the walls around
    a flat face). A one-ring with a slot missing (``used``; a new vertex on a
    boundary edge) lies in one face, planar whatever the surface, so its
    Laplacians count too: the largest ``|z|`` of all its 3-vectors.

    Examples
    --------
    >>> X = torch.zeros(2, 6, 9); X[1, 3, 8] = -0.5  # features="p": v_j, v_k, v_l
    >>> flatness(X, 9).tolist()
    [0.0, 0.5]
    >>> X = torch.zeros(2, 6, 33); X[:, :, 2] = 0.25  # p+l1+l2: a Laplacian of the centre off the plane
    >>> used = torch.tensor([[True] * 6, [True] * 5 + [False]])  # the second on a boundary
    >>> flatness(X, 33, used).tolist()
    [0.0, 0.25]
    """
    k = (D + 3) // 12
    V = half_flap_vectors(X, D)[..., 2].abs()
    positions = V[:, :, [k - 1, 2 * k - 1, 3 * k - 1]].amax(dim=(1, 2))
    return positions if used is None else torch.where(used.all(dim=1), positions, V.amax(dim=(1, 2)))


def domain_of(inputs, D):
    """The :class:`FilterDomain` of half-flap inputs: their bound, thinnest and flattest.

    :func:`nmr_lite.nmr.model.filter_domain` calls it.

    Parameters
    ----------
    inputs : iterable of (X, used)
        ``X`` (n, 6, D + e) float tensors and their (n, 6) bool masks (or None).
    D : int

    Returns
    -------
    FilterDomain
        A column never nonzero gets the smallest bound of the others;
        ``thinnest`` is at least :data:`DOMAIN_FLOOR`, ``flattest`` at least
        :data:`PLANAR_TOLERANCE`.

    Examples
    --------
    >>> X = torch.zeros(1, 6, 9, dtype=torch.float64); X[0, :, :3] = torch.tensor([1.0, 0.5, 0.1], dtype=torch.float64)
    >>> domain = domain_of([(X, None)], 9)
    >>> domain.bound[:3], round(domain.thinnest, 4), round(domain.flattest, 4)
    ((1.0, 0.5, 0.1), 0.5099, 0.1)
    """
    bound, thinnest, flattest = torch.zeros(D, dtype=torch.float64), np.inf, np.inf
    for X, used in inputs:
        if not len(X):
            continue
        bound = torch.maximum(bound, X[:, :, :D].abs().amax(dim=(0, 1)).to(bound))
        thinnest = min(thinnest, ring_widths(X, D, used).min().item())
        flattest = min(flattest, flatness(X, D, used).min().item())
    if not np.isfinite(thinnest):
        raise ValueError("a filter domain needs at least one input")
    positive = bound[bound > 0]
    bound = torch.where(bound > 0, bound, positive.min() if len(positive) else torch.tensor(1.0, dtype=bound.dtype))
    return FilterDomain(tuple(bound.tolist()), max(thinnest, DOMAIN_FLOOR), max(flattest, PLANAR_TOLERANCE))


FILTER_RULES = ("thin-rings", "bounded-inputs", "flat-rings")
"""The names of rules 1-3, in the order they act."""


def extend_filter(filter, X, used, domain, D, rules=FILTER_RULES):
    """The residual ``r`` of eq. 10: ``filter`` inside ``domain``, extended outside it by three rules.

    1. *Thin rings.* A one-ring of width ``w`` (:func:`ring_widths`) below
       ``domain.thinnest`` is stretched across x: y and z of every 3-vector
       times ``a = thinnest / w``; the residual's y and z are divided by ``a``
       (``w = 0``, every neighbour on a line: they are 0).
    2. *Beyond the bound.* The input is clipped to ``[-bound, bound]`` and the
       residual divided by ``rho >= 1``, the largest ratio of a value to its
       bound (1 inside).
    3. *Flat rings.* ``r_z`` is scaled by ``clip(2 z / flattest - 1, 0, 1)``,
       with ``z`` the one-ring's :func:`flatness` (its positions; with its
       Laplacians where a slot is missing): 0 on a one-ring flatter than
       ``flattest / 2``, the filter's from ``flattest`` on, linear between.
       A plane that rounding has bent (``z`` about 1e-12 of ``s``) gets no
       normal offset at all, so it stays a plane level after level; a fade
       that only reaches 0 at ``z = 0`` amplifies that bend (a quadratic one
       took a turned 1:1,000 fan 2.7e-4 of its extent off its plane by level
       3 at ``flattest`` = 1e-6).

    Rules 1 and 2 act on the input before rule 3 measures it. Inside the
    domain (``w >= thinnest``, ``rho = 1``, ``z >= flattest``) the result is
    ``filter(X, used)`` bit for bit; :meth:`nmr_lite.nmr.model.NMR.residual`
    calls it.

    Parameters
    ----------
    filter : callable
        ``filter(X, used) -> (n, 3)``: the network's residual in each frame.
    X : (n, 6, D + e) float tensor
    used : (n, 6) bool tensor or None
    domain : FilterDomain
    D : int
    rules : sequence of str
        The rules to apply, names of :data:`FILTER_RULES`; all by default.

    Returns
    -------
    (n, 3) float tensor

    Examples
    --------
    >>> net = lambda X, used: X[:, :, :3].sum(dim=1) + 0.1  # a "filter" that moves every vertex up by 0.1
    >>> domain = FilterDomain((1.0,) * 9, thinnest=0.05, flattest=1e-3)
    >>> X = torch.zeros(1, 6, 9, dtype=torch.float64)
    >>> X[0, :, :3] = torch.tensor([0.5, 0.3, 0.0], dtype=torch.float64)  # a flat ring
    >>> [round(x, 6) for x in extend_filter(net, X, None, domain, 9)[0].tolist()]  # no side to move to: r_z = 0
    [3.1, 1.9, 0.0]
    >>> X[0, :, 1] = 0.01  # and five times thinner than the thinnest
    >>> round(extend_filter(net, X, None, domain, 9)[0, 1].item(), 6)  # 6 x 0.05 + 0.1, squeezed back by 0.2
    0.08
    """
    n = len(X)
    ones = X.new_ones(n)
    V = half_flap_vectors(X, D)
    if "thin-rings" in rules:  # 1. thin rings
        across = (ring_widths(X, D, used) / domain.thinnest).clamp(max=1.0)
        stretch = 1 / torch.where(across > 0, across, 1.0)
        V = V * torch.stack([ones, stretch, stretch], dim=1)[:, None, None, :]
    V = V.reshape(n, 6, D)
    if "bounded-inputs" in rules:  # 2. beyond the bound
        bound = X.new_tensor(domain.bound)
        rho = (V.abs() / bound).amax(dim=(1, 2)).clamp(min=1.0)
        V = torch.maximum(torch.minimum(V, bound), -bound)
    X = torch.cat([V, X[:, :, D:]], dim=2)
    r = filter(X, used)
    if "flat-rings" in rules:  # 3. flat rings: no r_z below flattest / 2, all of it from flattest on
        fade = (2 * flatness(X, D, used) / domain.flattest - 1).clamp(min=0.0, max=1.0)
        r = r * torch.stack([ones, ones, fade], dim=1)
    if "thin-rings" in rules:
        r = r * torch.stack([ones, across, across], dim=1)
    if "bounded-inputs" in rules:
        r = r / rho[:, None]
    return r
