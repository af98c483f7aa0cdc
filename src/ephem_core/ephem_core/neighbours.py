"""Fixed-radius neighbour queries on a uniform grid, vectorised in numpy.

:func:`query_radius` answers "which items lie within ``radius`` of each query
point" for all queries at once, with no Python loop over points.

Method
------
1. The plane is cut into square cells of side ``radius`` (inflated by a
   relative 1e-9 so that floating-point rounding in ``floor`` can never put
   two points within ``radius`` more than one cell apart). The origin is the
   smallest coordinate of all points, so cell indices are non-negative.
2. Each item gets a cell key ``(cx + 1) * stride + (cy + 1)``; items are sorted
   by key once (``argsort``).
3. A query's 3 x 3 block of cells is 3 runs of consecutive keys (one per
   column ``cx - 1 .. cx + 1``), so 2 ``searchsorted`` calls over ``3 m``
   keys give every candidate range.
4. The ranges are expanded into flat candidate pairs (``repeat`` and a
   running offset), distances computed, pairs beyond ``radius`` dropped.
5. Pairs are sorted by (query, distance, item index) (see
   :func:`_order_by_query_distance_item`).

Cost is ``O((n + m) log n + pairs)``, against ``O(n m)`` for brute force: at a
fixed density of points, 1000 robots cost about 20 times 50, not 400. For
small inputs (``m * n <= BRUTE_MAX_PAIRS``) the all-pairs computation is
faster than the grid's fixed overhead of ~30 numpy calls, so ``method="auto"``
uses it there; both paths give identical results (property-tested).

A pair is kept when ``dx*dx + dy*dy <= radius*radius`` with
``dx = qx - px``, ``dy = qy - py``; ``distance`` is the square root of that
sum. Coordinates must be finite.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

_INFLATE = 1.0 + 1e-9
_DX = np.array([-1, 0, 1], dtype=np.int64)

#: ``query_radius(method="auto")`` uses brute force up to this many (query, item) pairs.
BRUTE_MAX_PAIRS = 10_000
_SMALL_SORT = 2048


class Neighbours(NamedTuple):
    """Result of :func:`query_radius`, in CSR form.

    ``query``, ``item`` and ``distance`` are flat arrays of the same length,
    one entry per (query, item) pair within the radius, sorted by query, then
    distance, then item index. The pairs of query ``q`` are the slice
    ``offsets[q]:offsets[q + 1]`` (``offsets`` has ``m + 1`` entries).
    """

    offsets: np.ndarray  # int64, shape (m + 1,)
    query: np.ndarray  # int64, shape (k,)
    item: np.ndarray  # int64, shape (k,)
    distance: np.ndarray  # float64, shape (k,)

    def items_of(self, q: int) -> np.ndarray:
        """Item indices of query ``q``, nearest first."""
        return self.item[self.offsets[q] : self.offsets[q + 1]]


def _empty(m: int) -> Neighbours:
    empty_i = np.zeros(0, dtype=np.int64)
    return Neighbours(np.zeros(m + 1, dtype=np.int64), empty_i, empty_i.copy(), np.zeros(0))


def _checked(
    qx: npt.ArrayLike, qy: npt.ArrayLike, px: npt.ArrayLike, py: npt.ArrayLike, radius: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, float]:
    """The inputs as float64 arrays, or ValueError naming what is wrong."""
    radius = float(radius)
    if not (radius > 0.0 and np.isfinite(radius)):
        raise ValueError(f"radius must be finite and > 0, got {radius}")
    qx, qy = np.asarray(qx, dtype=np.float64), np.asarray(qy, dtype=np.float64)
    px, py = np.asarray(px, dtype=np.float64), np.asarray(py, dtype=np.float64)
    if qx.shape != qy.shape or px.shape != py.shape or qx.ndim != 1 or px.ndim != 1:
        raise ValueError("qx, qy and px, py must be 1-D arrays of matching lengths")
    return qx, qy, px, py, radius


def query_radius(
    qx: np.ndarray,
    qy: np.ndarray,
    px: np.ndarray,
    py: np.ndarray,
    radius: float,
    *,
    exclude_self: bool = False,
    method: str = "auto",
) -> Neighbours:
    """All items ``(px[j], py[j])`` within ``radius`` of each query ``(qx[i], qy[i])``.

    ``exclude_self`` drops pairs with ``i == j`` (for queries that are the
    items themselves, e.g. robots seeing other robots).
    ``method``: ``"grid"``, ``"brute"``, or ``"auto"`` (brute force when
    ``m * n <= BRUTE_MAX_PAIRS``, where its few numpy calls beat the grid's
    fixed overhead, the grid otherwise). All give identical output.
    Raises ValueError for a non-positive or non-finite radius, mismatched
    array lengths or an unknown method.
    """
    if method == "auto":
        method = "brute" if np.size(qx) * np.size(px) <= BRUTE_MAX_PAIRS else "grid"
    if method == "brute":
        return query_radius_brute(qx, qy, px, py, radius, exclude_self=exclude_self)
    if method != "grid":
        raise ValueError(f"unknown method {method!r}, expected 'auto', 'grid' or 'brute'")
    qx, qy, px, py, radius = _checked(qx, qy, px, py, radius)
    m = qx.size
    if m == 0 or px.size == 0:
        return _empty(m)
    candidates = _grid_candidates(qx, qy, px, py, radius * _INFLATE)
    if candidates is None:
        return _empty(m)
    cand_q, cand_i = candidates
    dx = qx[cand_q] - px[cand_i]
    dy = qy[cand_q] - py[cand_i]
    d2 = dx * dx + dy * dy
    keep = d2 <= radius * radius
    if exclude_self:
        keep &= cand_q != cand_i
    return _sorted_neighbours(cand_q[keep], cand_i[keep], np.sqrt(d2[keep]), m)


def _grid_candidates(
    qx: np.ndarray, qy: np.ndarray, px: np.ndarray, py: np.ndarray, cell: float
) -> tuple[np.ndarray, np.ndarray] | None:
    """Steps 1-4 of the method: every (query, item) pair of neighbouring cells, or None if there is none."""
    x0 = min(qx.min(), px.min())
    y0 = min(qy.min(), py.min())
    pcx = np.floor((px - x0) / cell).astype(np.int64)
    pcy = np.floor((py - y0) / cell).astype(np.int64)
    qcx = np.floor((qx - x0) / cell).astype(np.int64)
    qcy = np.floor((qy - y0) / cell).astype(np.int64)
    stride = int(max(pcy.max(), qcy.max())) + 3  # room for cy - 1 .. cy + 1, shifted by 1
    ncols = int(max(pcx.max(), qcx.max())) + 3
    if ncols * stride >= 2**62:
        raise ValueError("point spread too large for the radius (grid key overflow)")

    pkey = (pcx + 1) * stride + (pcy + 1)
    order = np.argsort(pkey, kind="stable")
    skey = pkey[order]

    # For column cx + d, the 3 cells cy - 1 .. cy + 1 have keys lo .. lo + 2.
    lo = (qcx[:, None] + _DX[None, :] + 1) * stride + qcy[:, None]
    start = np.searchsorted(skey, lo.ravel(), side="left")
    end = np.searchsorted(skey, lo.ravel() + 2, side="right")
    counts = end - start
    total = int(counts.sum())
    if total == 0:
        return None

    run_begin = np.cumsum(counts) - counts
    pos = np.arange(total, dtype=np.int64) + np.repeat(start - run_begin, counts)
    cand_q = np.repeat(np.repeat(np.arange(qx.size, dtype=np.int64), 3), counts)
    return cand_q, order[pos]


def _sorted_neighbours(q: np.ndarray, it: np.ndarray, dist: np.ndarray, m: int) -> Neighbours:
    """Step 5 of the method: the kept pairs of ``m`` queries in (query, distance, item) order, in CSR form."""
    srt = _order_by_query_distance_item(q, dist, it, m)
    q, it, dist = q[srt], it[srt], dist[srt]
    offsets = np.zeros(m + 1, dtype=np.int64)
    np.cumsum(np.bincount(q, minlength=m), out=offsets[1:])
    return Neighbours(offsets, q, it, dist)


def _order_by_query_distance_item(
    q: np.ndarray, dist: np.ndarray, it: np.ndarray, m: int
) -> np.ndarray:
    """The permutation ``np.lexsort((it, dist, q))``, computed faster.

    A quicksort on distance, then a stable (radix, for small integer types)
    sort on the query index gives (query, distance) order; only when two pairs
    of one query have the very same distance (rare with real coordinates) is
    the full three-key lexsort needed to break the tie by item index.
    ``lexsort`` on float keys is ~15 times slower than this on 50k pairs.
    """
    if q.size < _SMALL_SORT:
        return np.lexsort((it, dist, q))  # cheaper than three passes when small
    qdtype = np.uint16 if m <= 0xFFFF else np.int64
    srt = np.argsort(dist)
    srt = srt[np.argsort(q.astype(qdtype)[srt], kind="stable")]
    qs, ds = q[srt], dist[srt]
    if np.any((qs[1:] == qs[:-1]) & (ds[1:] == ds[:-1])):
        return np.lexsort((it, dist, q))
    return srt


def query_radius_brute(
    qx: np.ndarray,
    qy: np.ndarray,
    px: np.ndarray,
    py: np.ndarray,
    radius: float,
    *,
    exclude_self: bool = False,
) -> Neighbours:
    """The ``O(n m)`` all-pairs form of :func:`query_radius` (same output).

    Faster than the grid for small inputs; the reference in tests.
    """
    qx, qy, px, py, radius = _checked(qx, qy, px, py, radius)
    if qx.size == 0 or px.size == 0:
        return _empty(qx.size)
    return neighbours_within(squared_distances(qx, qy, px, py), radius, exclude_self=exclude_self)


def squared_distances(qx: FloatArray, qy: FloatArray, px: FloatArray, py: FloatArray) -> FloatArray:
    """``d2[i, j] = dx*dx + dy*dy`` with ``dx = qx[i] - px[j]``: brute force's matrix (float64 1-D inputs).

    Exactly symmetric when the queries are the items (``a - b == -(b - a)``
    in floating point), which lets the world share one matrix between its
    robots' contacts and their sensing (ephem_world.world).
    """
    dx = qx[:, None] - px[None, :]
    dy = qy[:, None] - py[None, :]
    return dx * dx + dy * dy


def neighbours_within(d2: np.ndarray, radius: float, *, exclude_self: bool = False) -> Neighbours:
    """:func:`query_radius_brute`'s result from its matrix of squared distances (m x n, both > 0)."""
    m = d2.shape[0]
    keep = d2 <= radius * radius
    if exclude_self:
        k = min(m, d2.shape[1])
        if k == d2.shape[1]:  # the diagonal (i, i) of a C-ordered m x k matrix: every (k + 1)-th entry
            keep.reshape(-1)[: k * k : k + 1] = False
        else:
            keep[np.arange(k), np.arange(k)] = False
    q, it = keep.nonzero()
    q, it = q.astype(np.int64, copy=False), it.astype(np.int64, copy=False)
    return _sorted_neighbours(q, it, np.sqrt(d2[q, it]), m)
