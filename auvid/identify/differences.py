"""Forward-difference Jacobians of a residual function, one at a time or a batch of them
evaluated together (the searches' and the standard errors' derivatives)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "Differences",
    "ResidualFn",
    "fd_jacobian",
    "fd_jacobians",
    "forward_points",
    "difference",
    "JACOBIAN_VALUES",
]

Array = NDArray[np.float64]
ResidualFn = Callable[[list[Array], list[int]], "list[Array | None]"]
"""Residuals (channels x samples) of each of a list of points, None for an unusable one: the
points of a finite-difference Jacobian are evaluated in one call (simulated as one batch).
The second argument tags each point with the start it belongs to (a search over several
data sets at once, such as a bootstrap's refits, measures each start against its own)."""


JACOBIAN_VALUES = 4_000_000  # residual values evaluated at once by a batch of Jacobians


@dataclass(frozen=True)
class Differences:
    """Forward differences of the residuals r (channels x samples) at a point, per channel c:
    ``X[c, k]`` is the change of r_c over the step ``steps[k]`` along parameter k, and
    ``X[c, -1]`` is r_c itself; shape (channels, parameters + 1, samples). ``gram`` holds
    their inner products per channel, X[c] X[c]' (finite)."""

    X: Array
    steps: Array
    gram: Array

    @property
    def jacobian(self) -> Array:
        """d r / d x, shape (parameters, channels, samples)."""
        return self.X[:, :-1].transpose(1, 0, 2) / self.steps[:, None, None]

    def products(self) -> Array:
        """Per channel the inner products of [dr_c/dx_1, .., dr_c/dx_P, r_c], shape
        (channels, P + 1, P + 1): the Jacobian's Gram matrix, its products with r, |r|^2."""
        s = np.append(1.0 / self.steps, 1.0)
        return np.asarray(self.gram * s[:, None] * s[None, :])


def fd_jacobian(res: ResidualFn, x: Array, r: Array, rel: float) -> Differences | None:
    """d r / d x by forward differences (backward where the forward point is unusable); the
    forward points are evaluated together. None when neither is usable along some
    parameter."""
    return next(fd_jacobians(res, [x], [r], rel))


def fd_jacobians(
    res: ResidualFn, xs: list[Array], rs: list[Array], rel: float, tags: list[int] | None = None
) -> Iterator[Differences | None]:
    """:func:`fd_jacobian` at each of the points ``xs`` (residuals ``rs`` there), in turn:
    the forward points of as many points as JACOBIAN_VALUES residual values allow are
    evaluated as one batch (an hour-long log's Jacobians are formed one at a time)."""
    if not xs:
        return
    tags = list(range(len(xs))) if tags is None else tags
    per_point = max(1, xs[0].size * rs[0].size)
    group = max(1, JACOBIAN_VALUES // per_point)
    for g in range(0, len(xs), group):
        moved: list[Array] = []
        moved_tags: list[int] = []
        steps = []
        for x, tag in zip(xs[g : g + group], tags[g : g + group], strict=True):
            st, points = forward_points(x, rel)
            steps.append(st)
            moved += points
            moved_tags += [tag] * x.size
        forward = res(moved, moved_tags)
        del moved
        at = 0
        for x, r, st, tag in zip(
            xs[g : g + group], rs[g : g + group], steps, tags[g : g + group], strict=True
        ):
            yield difference(res, x, r, st, forward[at : at + x.size], tag)
            forward[at : at + x.size] = [None] * x.size  # freed as soon as used
            at += x.size


def forward_points(x: Array, rel: float) -> tuple[Array, list[Array]]:
    """The steps of x's forward differences and the points they reach, one per parameter."""
    st = rel * np.maximum(np.abs(x), 1e-3)
    points = []
    for k in range(x.size):
        y = x.copy()
        y[k] += st[k]
        points.append(y)
    return st, points


def difference(
    res: ResidualFn, x: Array, r: Array, st: Array, forward: list[Array | None], tag: int
) -> Differences | None:
    """The differences at x from its forward points' residuals, a backward point's where
    the forward one is unusable (None, or a difference that is not finite: its inner
    product says so without another pass); None when neither is usable along some
    parameter."""
    P = x.size
    X = np.empty((r.shape[0], P + 1, r.shape[1]))
    X[:, P] = r
    for k, ry in enumerate(forward):
        if ry is None:
            X[:, k] = np.nan  # unusable: its product says so, as a non-finite difference's
        else:
            np.subtract(ry, r, out=X[:, k])
    with np.errstate(all="ignore"):
        gram = X @ X.transpose(0, 2, 1)
    todo = [k for k in range(P) if not np.all(np.isfinite(gram[:, k, k]))]
    for k in todo:
        y = x.copy()
        y[k] -= st[k]
        back = res([y], [tag])[0]
        if back is None:
            return None
        np.subtract(r, back, out=X[:, k])
    if todo:
        with np.errstate(all="ignore"):
            gram = X @ X.transpose(0, 2, 1)
    if not np.all(np.isfinite(gram)):
        return None
    return Differences(X, st, gram)
