"""Rules 1-3: a trained filter's domain (:class:`~nmr_lite.rules.domain.FilterDomain`) and the filter outside it.

Inputs are :func:`~nmr_lite.nmr.descriptor.ring_input`'s ``X`` (n, 6, D + e) and its width ``D`` (33 for
``p+l1+l2``): 3-vectors in the frame of eqs. 2-4, over ``s``. Measured: ``docs/reference.md``, "The rules".
"""

from typing import NamedTuple

import numpy as np
import torch

DOMAIN_FLOOR = 1e-9  # a training one-ring collinear to rounding still leaves rule 1 a threshold
"""The smallest ``thinnest`` of a domain and ``flattest`` of neural subdivision's half-flap rule."""

PLANAR_TOLERANCE = 1e-6  # float32 CAD files stay planar; smooth test shapes reach it only where locally flat
"""The smallest ``flattest`` of a domain: a one-ring off its plane by less (units of ``s``) is planar."""


class FilterDomain(NamedTuple):
    """What a trained filter's input took on its training meshes; a checkpoint stores ``_asdict()``.

    ``bound`` (tuple of float): the largest ``|value|`` of each of the first ``D`` input columns; ``thinnest``,
    ``flattest`` (float): the smallest :func:`~nmr_lite.rules.domain.ring_widths` and ``flatness``.

    Examples
    --------
    >>> FilterDomain((1.0,) * 9, thinnest=0.03, flattest=1e-3).thinnest
    0.03
    """

    bound: tuple
    thinnest: float
    flattest: float


def checked_domain(domain, D):
    """``domain`` (a :class:`~nmr_lite.rules.domain.FilterDomain` or its dict) of floats, checked for width ``D``.

    Raises
    ------
    TypeError, ValueError
        Neither a FilterDomain nor a dict; a field missing or out of range (named).

    Examples
    --------
    >>> checked_domain({"bound": [1] * 9, "thinnest": 0.03, "flattest": 1e-3}, 9).bound[0]
    1.0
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
    """The 3-vectors of half-flap inputs, a view: ``(n, 6, D + e) -> (n, 6, D / 3, 3)`` (``e`` columns dropped).

    Examples
    --------
    >>> half_flap_vectors(torch.zeros(4, 6, 34), 33).shape  # p+l1+l2 and a boundary flag
    torch.Size([4, 6, 11, 3])
    """
    return X[:, :, :D].reshape(len(X), 6, D // 3, 3)


def ring_widths(X, D, used=None):
    """Each one-ring's width, (n,): the largest ``sqrt(y^2 + z^2)`` of ``v_j`` over its ``used`` (n, 6) slots.

    Examples
    --------
    >>> X = torch.zeros(1, 6, 9); X[0, :, :3] = torch.tensor([1.0, 0.02, 0.0])  # a sliver along x
    >>> ring_widths(X, 9).tolist()
    [0.019999999552965164]
    """
    width = torch.linalg.vector_norm(half_flap_vectors(X, D)[:, :, (D + 3) // 12 - 1, 1:], dim=-1)
    return (width if used is None else torch.where(used, width, 0)).amax(dim=1)


def flatness(X, D, used=None):
    """How far each one-ring leaves its plane, (n,): the largest ``|z|`` of ``v_j, v_k, v_l`` of its half-flaps.

    A ring with a slot not ``used`` (n, 6) lies in one face, a boundary edge's: then all its 3-vectors count.

    Examples
    --------
    >>> X = torch.zeros(2, 6, 33); X[:, :, 2] = 0.25  # p+l1+l2: a Laplacian of the centre off the plane
    >>> flatness(X, 33, torch.tensor([[True] * 6, [True] * 5 + [False]])).tolist()  # the second on a boundary
    [0.0, 0.25]
    """
    k = (D + 3) // 12
    V = half_flap_vectors(X, D)[..., 2].abs()
    positions = V[:, :, [k - 1, 2 * k - 1, 3 * k - 1]].amax(dim=(1, 2))
    return positions if used is None else torch.where(used.all(dim=1), positions, V.amax(dim=(1, 2)))


def domain_of(inputs, D):
    """The :class:`~nmr_lite.rules.domain.FilterDomain` of ``inputs``, ``(X, used)`` pairs, each of width ``D``.

    A column never nonzero gets the others' smallest bound; ``thinnest`` is at least ``DOMAIN_FLOOR``,
    ``flattest`` at least ``PLANAR_TOLERANCE``. Raises ValueError for no input.

    Examples
    --------
    >>> X = torch.zeros(1, 6, 9, dtype=torch.float64); X[0, :, :3] = X.new_tensor([1.0, 0.5, 0.1])
    >>> domain = domain_of([(X, None)], 9); domain.bound[:3], round(domain.thinnest, 4), round(domain.flattest, 4)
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
    """The residual ``r`` (n, 3) of eq. 10: ``filter(X, used)`` inside ``domain``, bit for bit; outside, ``rules``:

    1. ``"thin-rings"``: a ring of width ``w < thinnest`` (:func:`~nmr_lite.rules.domain.ring_widths`) gets
       y, z of every 3-vector times ``a = thinnest / w`` and those of ``r`` divided by ``a`` (0 if ``w = 0``);
    2. ``"bounded-inputs"``: ``X`` clipped to ``[-bound, bound]``, ``r`` divided by ``rho >= 1``, the largest
       ratio of a value to its bound;
    3. ``"flat-rings"``: ``r_z`` times ``clip(2 z / flattest - 1, 0, 1)``, ``z`` the ruled input's
       :func:`~nmr_lite.rules.domain.flatness`: 0 below ``flattest / 2``, so a plane stays a plane.

    ``filter(X, used) -> (n, 3)``; ``X`` (n, 6, D + e), ``used`` (n, 6) bool or None; ``rules``: ``FILTER_RULES``

    Examples
    --------
    >>> net = lambda X, used: X[:, :, :3].sum(dim=1) + 0.1  # a "filter" that moves every vertex up by 0.1
    >>> X = torch.zeros(1, 6, 9, dtype=torch.float64); X[0, :, :3] = X.new_tensor([0.5, 0.01, 0.0])  # flat, thin
    >>> [round(r, 6) for r in extend_filter(net, X, None, FilterDomain((1.0,) * 9, 0.05, 1e-3), 9)[0].tolist()]
    [3.1, 0.08, 0.0]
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
