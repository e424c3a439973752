"""Track-to-track fusion of the drone's delayed track list with the UGV's onboard tracks.

Each drone track enters as a measurement of the full state (x, y, vx, vy) with its own
covariance P_d and its own age: the list's ``source_t`` is when its positions were true,
so the track is first predicted over ``τ = t_f - source_t`` to the fusion time t_f with
the constant-velocity model (F(τ), Q(τ) of :mod:`uav_observer.kalman`):

    x_d' = F x_d,    P_d' = F P_d Fᵀ + Q

and the onboard tracks likewise from their own ``source_t``. Association is global
nearest neighbour on the position's Mahalanobis distance
``d² = Δpᵀ (P_o + P_d)⁻¹ Δp`` (position blocks), gated at the χ²(2) quantile of
``tracker.gate_probability``. A pair is fused as a Kalman update of the onboard track by
the drone track as a direct state measurement (H = I, R = P_d'), which is the
information-weighted mean of two independent estimates (Bar-Shalom, "track-to-track
fusion" without the cross-covariance: the two sensors' errors are independent, the
common process noise is neglected):

    K = P_o (P_o + P_d)⁻¹,   x = x_o + K (x_d - x_o),   P = (I - K) P_o

An unmatched track of either list passes through, predicted to t_f. Ids: a fused pair
and a drone-only track keep the drone's id (it saw the obstacle first, from afar, and the
planner's memory follows ids); an onboard-only track gets ``ONBOARD_ID_BASE + id``.
The fused list is stamped ``source_t = t_f``: every state in it belongs to that time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment
from scipy.stats import chi2

from protocol.codec import builder
from protocol.messages import Track, TrackList, TrackStatus
from uav_observer.kalman import Kinematics

__all__ = ["ONBOARD_ID_BASE", "TrackFusion", "fuse_pair", "predict_track"]

FloatArray = NDArray[np.float64]

ONBOARD_ID_BASE = 1 << 20
"""Offset of an onboard-only track's id, so it never meets a drone track's id."""

_COVARIANCE_FLOOR = 1e-6
"""Added to the innovation covariance's diagonal (m²): two exact (ideal) tracks of one
obstacle still give a finite Mahalanobis distance."""
_MISS = 1e9
_track = builder(Track)


def predict_track(x: FloatArray, P: FloatArray, tau: float,
                  kinematics: Kinematics) -> tuple[FloatArray, FloatArray]:
    """(x, y, vx, vy) and its covariance predicted over ``tau`` (s) with the CV model."""
    model = kinematics.motion_model(tau)
    # x' = F x,  P' = F P Fᵀ + Q
    return model.F @ x, model.F @ P @ model.F.T + model.Q


def fuse_pair(x_o: FloatArray, P_o: FloatArray, x_d: FloatArray,
              P_d: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The onboard estimate updated by the drone's as a measurement (H = I, R = P_d)."""
    S = P_o + P_d + np.eye(4) * _COVARIANCE_FLOOR
    # K = P_o S⁻¹  (solve: S is symmetric)
    K = np.linalg.solve(S, P_o).T
    x = x_o + K @ (x_d - x_o)
    P = (np.eye(4) - K) @ P_o
    return x, (P + P.T) / 2.0


@dataclass(frozen=True, slots=True, eq=False)
class _Stacked:
    """One list's tracks predicted to the fusion time."""

    tracks: tuple[Track, ...]
    x: FloatArray
    P: FloatArray


@dataclass(frozen=True, slots=True)
class TrackFusion:
    """Fuses a drone track list with an onboard one at the fusion time (module docstring)."""

    kinematics: Kinematics
    """Constant-velocity kinematics (the obstacles' A and the tracker's process noise)."""
    gate_probability: float = 0.99

    @property
    def gate(self) -> float:
        """χ²(2) quantile of the gate probability: the largest accepted d²."""
        return float(chi2.ppf(self.gate_probability, df=2))

    def stacked(self, tracks: TrackList, t: float) -> _Stacked:
        """``tracks`` as arrays, each predicted from its ``source_t`` to ``t``."""
        n = len(tracks.tracks)
        x = np.array([(k.x, k.y, k.vx, k.vy) for k in tracks.tracks]).reshape(n, 4)
        P = np.array([k.covariance for k in tracks.tracks]).reshape(n, 4, 4)
        if n == 0:
            return _Stacked((), x, P)
        # one age for the whole list: x' = F x, P' = F P Fᵀ + Q for every track at once
        model = self.kinematics.motion_model(max(t - tracks.source_t, 0.0))
        return _Stacked(tracks.tracks, x @ model.F.T, model.F @ P @ model.F.T + model.Q)

    def associate(self, onboard: _Stacked, drone: _Stacked) -> list[tuple[int, int]]:
        """Gated global nearest neighbour pairs (onboard index, drone index)."""
        if len(onboard.tracks) == 0 or len(drone.tracks) == 0:
            return []
        dp = onboard.x[:, None, :2] - drone.x[None, :, :2]
        S = onboard.P[:, None, :2, :2] + drone.P[None, :, :2, :2] + np.eye(2) * _COVARIANCE_FLOOR
        # d² = Δpᵀ S⁻¹ Δp for every pair
        d2 = np.einsum("abi,abi->ab", dp, np.linalg.solve(S, dp[..., None])[..., 0])
        cost = np.where(d2 <= self.gate, d2, _MISS)
        rows, cols = linear_sum_assignment(cost)
        return [(int(i), int(j)) for i, j in zip(rows, cols, strict=True)
                if cost[i, j] < _MISS]

    def fuse(self, drone: TrackList | None, onboard: TrackList, tick: int,
             t: float) -> TrackList:
        """One fused list at ``t`` (s); ``drone`` None when no drone list has arrived."""
        ob = self.stacked(onboard, t)
        dr = self.stacked(drone, t) if drone is not None else _Stacked(
            (), np.empty((0, 4)), np.empty((0, 4, 4)))
        pairs = self.associate(ob, dr)
        used_o, used_d = {i for i, _ in pairs}, {j for _, j in pairs}
        out = []
        for i, j in pairs:
            x, P = fuse_pair(ob.x[i], ob.P[i], dr.x[j], dr.P[j])
            out.append(_joined(ob.tracks[i], dr.tracks[j], x, P))
        out += [_moved(k, dr.x[j], dr.P[j], k.id) for j, k in enumerate(dr.tracks)
                if j not in used_d]
        out += [_moved(k, ob.x[i], ob.P[i], ONBOARD_ID_BASE + k.id)
                for i, k in enumerate(ob.tracks) if i not in used_o]
        blind = onboard.blind and (drone is None or drone.blind)
        return TrackList(tick=tick, t=t, stamp_ns=0, tracks=tuple(out), source_tick=tick,
                         source_t=t, blind=blind)


def _moved(k: Track, x: FloatArray, P: FloatArray, track_id: int) -> Track:
    s = x.tolist()
    moved: Track = _track(track_id, s[0], s[1], s[2], s[3], tuple(P.reshape(16).tolist()), k.radius,
                  k.status, k.hits, k.age, k.measurement)
    return moved


def _joined(o: Track, d: Track, x: FloatArray, P: FloatArray) -> Track:
    """A fused pair: the drone's id, the larger radius, confirmed if either is."""
    s = x.tolist()
    confirmed = TrackStatus.CONFIRMED in (o.status, d.status)
    joined: Track = _track(d.id, s[0], s[1], s[2], s[3], tuple(P.reshape(16).tolist()),
                  max(o.radius, d.radius),
                  TrackStatus.CONFIRMED if confirmed else TrackStatus.TENTATIVE,
                  o.hits + d.hits, max(o.age, d.age), o.measurement or d.measurement)
    return joined
