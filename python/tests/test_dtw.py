"""DTW from Python against a textbook O(n m) dynamic programme written here."""

import numpy as np
import pytest

import im2path


def reference_dtw(a, b, band=None):
    """Accumulated Euclidean cost of the optimal alignment; with `band`, cell (i, j) only
    where |j - i (m-1)/(n-1)| <= band (for n == m: |j - i| <= band)."""
    n, m = len(a), len(b)
    cost = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)
    d = np.full((n + 1, m + 1), np.inf)
    d[0, 0] = 0.0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            centre = (i - 1) * (m - 1) / (n - 1)
            if band is not None and abs((j - 1) - centre) > band:
                continue
            d[i, j] = cost[i - 1, j - 1] + min(d[i - 1, j - 1], d[i - 1, j], d[i, j - 1])
    return d[n, m]


def test_cost_equals_the_reference_on_random_paths():
    rng = np.random.default_rng(0)
    for _ in range(20):
        n, m, dim = rng.integers(2, 60), rng.integers(2, 60), rng.integers(1, 4)
        a, b = rng.normal(size=(n, dim)) * 10, rng.normal(size=(m, dim)) * 10
        r = im2path.dtw(a, b)
        assert r.cost == pytest.approx(reference_dtw(a, b), rel=1e-12)
        assert r.px == pytest.approx(r.cost / (n + m), rel=1e-15)
        assert r.mean_aligned_px == pytest.approx(r.cost / r.steps, rel=1e-15)
        assert r.path is None


def test_banded_cost_equals_the_banded_reference():
    rng = np.random.default_rng(1)
    for band in [1, 3, 10]:
        a, b = np.cumsum(rng.normal(size=(40, 2)), axis=0), np.cumsum(rng.normal(size=(40, 2)), axis=0)
        assert im2path.dtw(a, b, band=band).cost == pytest.approx(reference_dtw(a, b, band), rel=1e-12)
        assert im2path.dtw(a, b, band=band).cost >= im2path.dtw(a, b).cost


def test_the_warping_path_is_valid_and_sums_to_the_cost():
    rng = np.random.default_rng(2)
    a, b = rng.normal(size=(25, 2)), rng.normal(size=(31, 2))
    r = im2path.dtw(a, b, path=True)
    p = r.path
    assert p.dtype == np.int64 and p.shape == (r.steps, 2)
    assert tuple(p[0]) == (0, 0) and tuple(p[-1]) == (24, 30)
    steps = np.diff(p, axis=0)
    assert set(map(tuple, steps)) <= {(1, 1), (1, 0), (0, 1)}
    assert np.linalg.norm(a[p[:, 0]] - b[p[:, 1]], axis=1).sum() == pytest.approx(r.cost, rel=1e-12)


def test_inputs_in_any_layout_give_the_same_answer():
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(30, 2)), rng.normal(size=(20, 2))
    expected = im2path.dtw(a, b).cost
    assert im2path.dtw(np.asfortranarray(a), b).cost == expected
    assert im2path.dtw(a.astype(np.float32), b.astype(np.float32)).cost == pytest.approx(expected, rel=1e-6)
    assert im2path.dtw(a.tolist(), b[::-1][::-1]).cost == expected
    big = rng.normal(size=(60, 4))
    assert im2path.dtw(big[::2, :2], b).cost == im2path.dtw(np.ascontiguousarray(big[::2, :2]), b).cost
