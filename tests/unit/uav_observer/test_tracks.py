"""A track set's packed blocks (uav_observer/tracks.py): the same tracks as its fields,
read-only, and kept packed through a selection."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from uav_observer.tracks import TrackSet

MakeTracks = Callable[[np.random.Generator, int, int], TrackSet]
FIELDS = ("ids", "x", "P", "radius", "hits", "history", "misses", "age", "confirmed", "z")


def _same(a: TrackSet, b: TrackSet) -> bool:
    return all(np.array_equal(getattr(a, name), getattr(b, name)) for name in FIELDS)


@pytest.mark.parametrize("dim", [4, 6])
def test_a_packed_set_holds_its_fields_numbers(dim: int, make_tracks: MakeTracks) -> None:
    rng = np.random.default_rng(dim)
    tracks = make_tracks(rng, 7, dim)
    tracks = TrackSet(tracks.ids, tracks.x, tracks.P, rng.uniform(0.2, 0.4, 7),
                      rng.integers(0, 9, 7), rng.integers(0, 31, 7), rng.integers(0, 3, 7),
                      rng.integers(1, 9, 7), rng.random(7) < 0.5, rng.normal(size=(7, 2)))
    floats, ints = tracks.packed()
    assert floats.shape == (7, dim + dim * dim + 3)
    assert ints.shape == (7, 5)
    packed = TrackSet.from_packed(dim, floats, ints, tracks.confirmed)
    assert packed.blocks is not None
    assert _same(packed, tracks)
    for name in FIELDS:  # a value: no field can be written through
        assert not getattr(packed, name).flags.writeable, name
    keep = np.array([True, False, True, True, False, False, True])
    picked = packed.select(keep)
    assert picked.blocks is not None
    assert _same(picked, tracks.select(keep))
    moved = tracks.with_floats(floats * 2.0)
    assert np.array_equal(moved.P, tracks.P * 2.0)
    assert np.array_equal(moved.ids, tracks.ids)
    assert np.array_equal(moved.radius, tracks.radius * 2.0)
