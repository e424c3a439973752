"""The tracker's tracks, stacked: one row per track, so every stage is vectorised.

A :class:`TrackSet` is a value: stages build new ones and never write into an old one
(the arrays are made read-only to enforce it).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from protocol.scenario import TrackerConfig

__all__ = ["TrackManagement", "TrackSet"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

set_writeable = cast(Callable[[NDArray[Any], bool], None], np.ndarray.setflags)
"""``setflags(array, write)``, positional (numpy's stubs only know the keyword form)."""


@dataclass(frozen=True, slots=True, eq=False)
class TrackSet:
    """n tracks of state dimension d.

    ``x`` (n, d) states, ``P`` (n, d, d) covariances (state order of :mod:`kalman`),
    ``ids`` (n,) stable track ids, ``radius`` (n,) mean measured radius (m),
    ``hits`` (n,) associated detections so far, ``history`` (n,) bit mask of the last
    frames (bit 0 = latest; 1 = hit), ``misses`` (n,) consecutive misses, ``age`` (n,)
    sensor frames since initiation (1 on the frame it starts), ``confirmed`` (n,),
    ``z`` (n, 2) the last associated detection (m; the state's position when omitted).

    A set the tracker's compiled frame builds (:meth:`from_packed`) holds its numbers in
    two blocks, one row per track: the floats ``x | P | z | radius`` and the ints
    ``ids | hits | history | misses | age``; the fields are views of them, so the next
    frame passes a track's whole state to a loop, or drops tracks, in one call per block.
    """

    ids: IntArray
    x: FloatArray
    P: FloatArray
    radius: FloatArray
    hits: IntArray
    history: IntArray
    misses: IntArray
    age: IntArray
    confirmed: BoolArray
    z: FloatArray = field(default_factory=lambda: np.empty((0, 2)))
    blocks: tuple[FloatArray, IntArray] | None = field(default=None, repr=False, kw_only=True)
    """The (floats, ints) blocks the fields are views of, or None (see the class)."""

    def __post_init__(self) -> None:
        if self.z.shape[0] != self.x.shape[0]:
            object.__setattr__(self, "z", np.array(self.x[:, :2], dtype=np.float64))
        # spelled out and positional: a set is built several times a frame, and the
        # keyword form of setflags costs twice as much
        set_writeable(self.ids, False)
        set_writeable(self.x, False)
        set_writeable(self.P, False)
        set_writeable(self.radius, False)
        set_writeable(self.hits, False)
        set_writeable(self.history, False)
        set_writeable(self.misses, False)
        set_writeable(self.age, False)
        set_writeable(self.confirmed, False)
        set_writeable(self.z, False)

    def __len__(self) -> int:
        return int(self.ids.shape[0])

    @property
    def dim(self) -> int:
        """State dimension d."""
        return int(self.x.shape[1])

    @classmethod
    def empty(cls, dim: int) -> TrackSet:
        """No tracks, state dimension ``dim``."""
        ints = np.empty(0, dtype=np.int64)
        return cls(ints, np.empty((0, dim)), np.empty((0, dim, dim)), np.empty(0),
                   ints, ints, ints, ints, np.empty(0, dtype=np.bool_))

    @classmethod
    def from_packed(cls, dim: int, floats: FloatArray, ints: IntArray,
                    confirmed: BoolArray) -> TrackSet:
        """The set whose fields are views of ``floats`` (n, d + d² + 3) and ``ints`` (n, 5)
        (see the class), with ``confirmed`` (n,); the three are made read-only here."""
        set_writeable(floats, False)
        set_writeable(ints, False)
        set_writeable(confirmed, False)
        d, dd = dim, dim * dim
        tracks = object.__new__(cls)
        # the views of read-only blocks are read-only: no flag to set on each
        fill = object.__setattr__
        fill(tracks, "ids", ints[:, 0])
        fill(tracks, "x", floats[:, :d])
        fill(tracks, "P", floats[:, d:d + dd].reshape(floats.shape[0], d, d))
        fill(tracks, "radius", floats[:, d + dd + 2])
        fill(tracks, "hits", ints[:, 1])
        fill(tracks, "history", ints[:, 2])
        fill(tracks, "misses", ints[:, 3])
        fill(tracks, "age", ints[:, 4])
        fill(tracks, "confirmed", confirmed)
        fill(tracks, "z", floats[:, d + dd:d + dd + 2])
        fill(tracks, "blocks", (floats, ints))
        return tracks

    def with_floats(self, floats: FloatArray) -> TrackSet:
        """These tracks' counters with the floats block ``floats`` (see the class) in
        place of theirs, made read-only here."""
        set_writeable(floats, False)
        ints = self.packed()[1]
        set_writeable(ints, False)
        d, n = self.dim, floats.shape[0]
        tracks = object.__new__(TrackSet)
        fill = object.__setattr__
        fill(tracks, "ids", self.ids)
        fill(tracks, "hits", self.hits)
        fill(tracks, "history", self.history)
        fill(tracks, "misses", self.misses)
        fill(tracks, "age", self.age)
        fill(tracks, "confirmed", self.confirmed)
        fill(tracks, "x", floats[:, :d])
        fill(tracks, "P", floats[:, d:d * (d + 1)].reshape(n, d, d))
        fill(tracks, "z", floats[:, d * (d + 1):d * (d + 1) + 2])
        fill(tracks, "radius", floats[:, d * (d + 1) + 2])
        fill(tracks, "blocks", (floats, ints))
        return tracks

    def packed(self) -> tuple[FloatArray, IntArray]:
        """The (floats, ints) blocks of :meth:`from_packed`, built once for any other set."""
        if self.blocks is not None:
            return self.blocks
        n = len(self)
        floats = np.concatenate(
            (self.x, self.P.reshape(n, self.dim**2), self.z, self.radius[:, None]), axis=1)
        ints = np.stack((self.ids, self.hits, self.history, self.misses, self.age),
                        axis=1).astype(np.int64, copy=False)
        # read-only as a packed set's blocks are: the compiled frame sees one kind
        set_writeable(floats, False)
        set_writeable(ints, False)
        return floats, ints

    def select(self, index: IntArray | BoolArray) -> TrackSet:
        """The tracks picked by an index array or boolean mask."""
        if self.blocks is not None:
            floats, ints = self.blocks
            return TrackSet.from_packed(self.dim, floats[index], ints[index],
                                        self.confirmed[index])
        return TrackSet(*(getattr(self, name)[index] for name in _FIELDS))

    def concat(self, other: TrackSet) -> TrackSet:
        """These tracks followed by ``other``'s."""
        if len(other) == 0:
            return self
        if len(self) == 0:
            return other
        return TrackSet(*(np.concatenate((getattr(self, name), getattr(other, name)))
                          for name in _FIELDS))

    def position_variance(self) -> FloatArray:
        """Largest eigenvalue (m²) of each track's 2x2 position covariance, shape (n,)."""
        a, b, c = self.P[:, 0, 0], self.P[:, 0, 1], self.P[:, 1, 1]
        # lambda_max = (a + c)/2 + sqrt(((a - c)/2)^2 + b^2)
        return np.asarray((a + c) / 2.0 + np.hypot((a - c) / 2.0, b), dtype=np.float64)


_FIELDS = ("ids", "x", "P", "radius", "hits", "history", "misses", "age", "confirmed", "z")
"""The per-track arrays of a :class:`TrackSet`, in its constructor's order."""


@dataclass(frozen=True, slots=True)
class TrackManagement:
    """Track life cycle: M-of-N confirmation and the deletion rules (``TrackerConfig``)."""

    confirm_hits: int = 3
    """M: hits needed within a track's first N frames (or any N-frame window) to confirm."""
    confirm_window: int = 5
    """N of the M-of-N rule, at most 62 (the history is an int64 bit mask)."""
    delete_misses: int = 3
    """K: a track is deleted after this many consecutive misses."""
    max_position_variance: float = 4.0
    """A track is deleted when its position variance (largest eigenvalue, m²) exceeds this."""

    @classmethod
    def from_config(cls, config: TrackerConfig) -> TrackManagement:
        """The rules of ``config``."""
        return cls(config.confirm_hits, min(config.confirm_window, 62), config.delete_misses,
                   config.max_position_variance)

    def window_hits(self, history: IntArray) -> IntArray:
        """Hits within the last N frames, from the history bit masks."""
        # the history holds only the last N bits: its population count
        return np.bitwise_count(history).astype(np.int64)
