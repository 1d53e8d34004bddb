"""Exact row matching (the hash join of contact keys and pair lists)."""

import numpy as np
import pytest

from floesim.geometry.row_match import match_rows


def reference(new, old):
    where = {tuple(row): b for b, row in enumerate(old.tolist())}
    hits = [(a, where[tuple(row)]) for a, row in enumerate(new.tolist()) if tuple(row) in where]
    return np.array([h[0] for h in hits], dtype=np.int64), np.array([h[1] for h in hits], dtype=np.int64)


@pytest.mark.parametrize("n", [0, 1, 7, 2000])
def test_matches_a_dictionary_join(n):
    rng = np.random.default_rng(n)
    old = np.unique(rng.integers(-4, 4, (n, 3)), axis=0)
    new = np.unique(rng.integers(-4, 4, (n, 3)), axis=0)
    rng.shuffle(old)
    rng.shuffle(new)
    a, b = match_rows(new, old)
    ra, rb = reference(new, old)
    assert np.array_equal(a, ra) and np.array_equal(b, rb)
    if n == 2000:
        assert 0 < a.size < new.shape[0]


def test_keys_never_alias():
    """Rows that a packed key (id_i * 2**24 + id_j), a truncated hash or float conversion would
    confuse are kept apart: every column is compared exactly."""
    big = 2**62
    old = np.array([[1, 2**24 + 5, 0], [2, 5, 0], [big, -big, 7], [big + 1, -big, 7], [-1, -1, -1]], dtype=np.int64)
    new = np.array([[2, 5, 0], [big + 1, -big, 7], [1, 5, 2**24], [big, -big + 1, 7], [-1, -1, -1]], dtype=np.int64)
    a, b = match_rows(new, old)
    assert a.tolist() == [0, 1, 4] and b.tolist() == [1, 3, 4]


def test_many_colliding_slots():
    """A table of 50 000 rows differing only in one column, matched against its reverse: a
    comparison that skipped that column would take the first row on each probe path (checked)."""
    old = np.zeros((50000, 4), dtype=np.int64)
    old[:, 2] = np.arange(50000) * 1024
    a, b = match_rows(old[::-1], old)
    assert np.array_equal(a, np.arange(50000)) and np.array_equal(b, np.arange(50000)[::-1])


def test_shapes_checked():
    with pytest.raises(ValueError, match="same columns"):
        match_rows(np.zeros((2, 3), np.int64), np.zeros((2, 4), np.int64))
