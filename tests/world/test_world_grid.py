"""The uniform-grid neighbour query agrees with brute force, order included."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ephem_core.neighbours import BRUTE_MAX_PAIRS, query_radius

coord = st.floats(min_value=-50.0, max_value=50.0, allow_nan=False, allow_infinity=False)
points = st.lists(st.tuples(coord, coord), max_size=40)
radii = st.floats(min_value=0.05, max_value=30.0)


def reference(qx, qy, px, py, radius, exclude_self=False):
    """Independent all-pairs reference: plain double loop order via lexsort."""
    qx, qy, px, py = (np.asarray(a, dtype=np.float64) for a in (qx, qy, px, py))
    dx = qx[:, None] - px[None, :]
    dy = qy[:, None] - py[None, :]
    d2 = dx * dx + dy * dy
    keep = d2 <= radius * radius
    if exclude_self:
        keep &= np.arange(qx.size)[:, None] != np.arange(px.size)[None, :]
    q, it = np.nonzero(keep)
    dist = np.sqrt(d2[q, it])
    srt = np.lexsort((it, dist, q))
    offsets = np.concatenate(([0], np.cumsum(np.bincount(q, minlength=qx.size))))
    return offsets, q[srt], it[srt], dist[srt]


def assert_same(a, b):
    """Neighbours (or the reference's tuple): offsets, query, item, distance all equal."""
    for got, want in zip(a, b, strict=True):
        assert np.array_equal(got, want)


def split(pts):
    arr = np.array(pts, dtype=np.float64).reshape(-1, 2)
    return arr[:, 0], arr[:, 1]


@settings(max_examples=150, deadline=None)
@given(points, points, radii)
def test_matches_brute_force(queries, items, radius):
    qx, qy = split(queries)
    px, py = split(items)
    ref = reference(qx, qy, px, py, radius)
    for method in ("grid", "brute"):
        assert_same(query_radius(qx, qy, px, py, radius, method=method), ref)


@settings(max_examples=100, deadline=None)
@given(points, radii)
def test_matches_brute_force_self_excluded(pts, radius):
    x, y = split(pts)
    got = query_radius(x, y, x, y, radius, exclude_self=True, method="grid")
    assert_same(got, reference(x, y, x, y, radius, exclude_self=True))
    assert not np.any(got.query == got.item)


@settings(max_examples=100, deadline=None)
@given(
    st.lists(st.tuples(st.integers(-6, 6), st.integers(-6, 6)), max_size=40),
    st.sampled_from([0.1, 0.3, 1.0 / 3.0, 0.7, 2.0]),
)
def test_points_on_cell_boundaries_and_ties(cells, radius):
    # Points on multiples of the radius: distances exactly equal to the radius,
    # many ties, and coordinates right on cell edges.
    x, y = split([(i * radius, j * radius) for i, j in cells])
    assert_same(
        query_radius(x, y, x, y, radius, method="grid"), reference(x, y, x, y, radius)
        )


def test_sorted_by_distance_then_index():
    px = np.array([1.0, -1.0, 0.0, 0.5, 3.0])
    py = np.array([0.0, 0.0, 1.0, 0.0, 0.0])
    nb = query_radius(np.array([0.0]), np.array([0.0]), px, py, 1.0, method="grid")
    assert nb.items_of(0).tolist() == [3, 0, 1, 2]
    assert nb.distance.tolist() == [0.5, 1.0, 1.0, 1.0]
    assert nb.offsets.tolist() == [0, 4]


def test_empty_inputs_and_bad_radius():
    e = np.zeros(0)
    nb = query_radius(np.array([1.0, 2.0]), np.array([0.0, 0.0]), e, e, 1.0)
    assert nb.offsets.tolist() == [0, 0, 0]
    assert nb.item.size == 0
    assert query_radius(e, e, np.array([1.0]), np.array([1.0]), 1.0).offsets.tolist() == [0]
    for method in ("grid", "brute"):
        for bad in (0.0, -1.0, np.inf, np.nan):
            with pytest.raises(ValueError, match="radius must be finite and > 0"):
                query_radius(e, e, e, e, bad, method=method)
        with pytest.raises(ValueError, match="must be 1-D arrays of matching lengths"):
            query_radius(np.zeros(2), np.zeros(3), e, e, 1.0, method=method)


def test_large_random_cloud_matches_brute_force():
    rng = np.random.default_rng(5)
    x, y = rng.uniform(0, 20, 400), rng.uniform(0, 20, 400)
    tx, ty = rng.uniform(0, 20, 300), rng.uniform(0, 20, 300)
    assert_same(query_radius(x, y, tx, ty, 2.0), reference(x, y, tx, ty, 2.0))
    assert_same(
        query_radius(x, y, x, y, 0.3, exclude_self=True),
        reference(x, y, x, y, 0.3, exclude_self=True),
    )


def test_pairs_exactly_one_radius_apart_across_cell_edges():
    # Without the cell inflation, floor() rounding puts some of these pairs two
    # cells apart and the grid misses them (found by search, e.g. r = 0.05).
    rng = np.random.default_rng(1)
    for radius in (0.05, 1.0 / 3.0, 0.1, 0.3):
        x0 = rng.uniform(-1.0, 1.0)
        a = x0 + np.arange(1, 201) * radius
        for _ in range(2):
            a = np.where(rng.random(a.size) < 0.5, np.nextafter(a, -np.inf), a)
        x = np.concatenate(([x0], a, a + radius))
        y = np.zeros_like(x)
        assert_same(
            query_radius(x, y, x, y, radius, method="grid"), reference(x, y, x, y, radius)
        )


def test_auto_method_switches_and_agrees():
    rng = np.random.default_rng(8)
    for n in (10, 99, 101, 300):  # around and past BRUTE_MAX_PAIRS for n x n
        x, y = rng.uniform(0, 10, n), rng.uniform(0, 10, n)
        ref = reference(x, y, x, y, 1.5, exclude_self=True)
        for method in ("auto", "grid", "brute"):
            assert_same(query_radius(x, y, x, y, 1.5, exclude_self=True, method=method), ref)
    assert 99 * 99 <= BRUTE_MAX_PAIRS < 101 * 101
    with pytest.raises(ValueError, match="unknown method"):
        query_radius(x, y, x, y, 1.0, method="kd")


def test_many_exact_ties_in_a_large_lattice():
    # > 2048 pairs with equal distances: the fast sort must fall back to break ties by index.
    i, j = np.meshgrid(np.arange(30), np.arange(30))
    x, y = (i.ravel() * 0.5).astype(float), (j.ravel() * 0.5).astype(float)
    got = query_radius(x, y, x, y, 1.0, exclude_self=True, method="grid")
    assert got.item.size > 2048
    assert_same(got, reference(x, y, x, y, 1.0, exclude_self=True))
