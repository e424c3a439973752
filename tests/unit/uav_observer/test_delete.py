"""Deletion: K misses, diverged covariance, hopeless tentative tracks."""

from __future__ import annotations

import numpy as np

from uav_observer.delete import delete_tracks
from uav_observer.tracks import TrackManagement, TrackSet


def tracks(misses: list[int], age: list[int], history: list[int], confirmed: list[bool],
           variance: list[float]) -> TrackSet:
    n = len(misses)
    P = np.array([np.diag([v, v, 1.0, 1.0]) for v in variance])
    return TrackSet(np.arange(10, 10 + n, dtype=np.int64), np.zeros((n, 4)), P, np.full(n, 0.25),
                    np.ones(n, dtype=np.int64), np.array(history, dtype=np.int64),
                    np.array(misses, dtype=np.int64), np.array(age, dtype=np.int64),
                    np.array(confirmed))


MANAGEMENT = TrackManagement(confirm_hits=3, confirm_window=5, delete_misses=3,
                             max_position_variance=4.0)


def test_confirmed_track_deleted_on_the_kth_miss() -> None:
    kept = delete_tracks(tracks([2, 3], [9, 9], [0b11100, 0b11000], [True, True], [0.1, 0.1]),
                         MANAGEMENT)
    assert kept.ids.tolist() == [10]


def test_track_deleted_when_its_position_variance_grows_too_large() -> None:
    kept = delete_tracks(tracks([0, 0], [9, 9], [0b11111] * 2, [True, True], [3.9, 4.1]),
                         MANAGEMENT)
    assert kept.ids.tolist() == [10]


def test_a_large_trace_alone_deletes_nothing() -> None:
    # trace 5 > 4, but the largest eigenvalue is 2.5: the eigenvalue decides
    kept = delete_tracks(tracks([0, 0], [9, 9], [0b11111] * 2, [True, True], [2.5, 4.5]),
                         MANAGEMENT)
    assert kept.ids.tolist() == [10]


def test_tentative_track_deleted_once_m_of_n_is_out_of_reach() -> None:
    # age 3 with 1 hit: 2 frames left, 1 + 2 = 3 still reachable; age 4 with 1 hit is not;
    # age 5 (window over) with 2 hits is not; age 5 with 3 hits would be confirmed already
    kept = delete_tracks(tracks([2, 1, 0], [3, 4, 5], [0b100, 0b0100, 0b00101],
                                [False, False, False], [0.1] * 3), MANAGEMENT)
    assert kept.ids.tolist() == [10]


def test_nothing_to_delete_returns_the_same_tracks() -> None:
    t = tracks([0], [1], [1], [False], [0.1])
    assert delete_tracks(t, MANAGEMENT) is t
