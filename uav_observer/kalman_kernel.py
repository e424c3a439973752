"""The tracker's stages through compiled loops when numba is installed, the array forms
otherwise.

At the sizes of a frame (tens of tracks) the array forms of predict, gate, update and
delete cost a microsecond per numpy call, and the batched matrix products one BLAS call
per track; the loops of :mod:`uav_observer.kalman_loops` do a stage in one call. They
give the array forms' numbers to the bit (tests/unit/uav_observer/test_kalman_kernel.py),
and run only where seeded probes confirm it on this machine (:func:`compiled`): without
numba (the ``fast`` extra), or where this machine's BLAS sums in another order, every
stage takes its array form, as fast as it ever was.
"""

from __future__ import annotations

import functools

import numpy as np

from protocol.compiled import compile_loop
from uav_observer.frame_loops import (
    gated_problem_loops,
    predict_gate_loops,
    predict_packed_loops,
    update_initiate_loops,
)
from uav_observer.kalman_loops import delete_loops, gate_loops, predict_loops, update_loops

__all__ = ["compiled", "delete_kernel", "gate_kernel", "predict_gate_kernel", "predict_kernel",
           "predict_packed_kernel", "problem_kernel", "update_initiate_kernel",
           "update_kernel"]

predict_kernel, _NUMBA = compile_loop(predict_loops)
gate_kernel, _ = compile_loop(gate_loops)
update_kernel, _ = compile_loop(update_loops)
delete_kernel, _ = compile_loop(delete_loops)
predict_packed_kernel, _ = compile_loop(predict_packed_loops)
update_initiate_kernel, _ = compile_loop(update_initiate_loops)
problem_kernel, _ = compile_loop(gated_problem_loops)
predict_gate_kernel, _ = compile_loop(predict_gate_loops)


@functools.cache
def compiled() -> bool:
    """Whether the compiled loops run: numba is installed and, on seeded probes run once
    per process (which also compiles or loads every loop), they give this machine's
    array forms to the bit, for both state sizes; else every stage takes its array form."""
    if not _NUMBA:
        return False
    return all(_agrees(np.random.default_rng([seed, kind]), kind)
               for seed in range(3) for kind in (0, 1))


def _agrees(rng: np.random.Generator, kind: int) -> bool:
    """One probe: random tracks of the CV (0) or CA (1) model through the loops and the
    array forms of predict and update (the two that sum products), compared bit for bit."""
    from uav_observer.association import gate_pairs
    from uav_observer.kalman import Kinematics
    from uav_observer.predict import predict_arrays
    from uav_observer.sensor import Detections
    from uav_observer.tracks import TrackSet
    from uav_observer.update import kalman_update

    model = Kinematics(("cv", "ca")[kind], position_noise=0.3).motion_model(0.1)
    n, d = 9, model.dim
    x = rng.normal(size=(n, d))
    root = rng.normal(size=(n, d, d))
    P = root @ root.transpose(0, 2, 1) + np.eye(d)
    x_loop, P_loop = predict_kernel(x, P, model.F, model.Q)
    x_array, P_array = predict_arrays(x, P, model)
    z = x[:, :2] + rng.normal(size=(n, 2))
    rows = np.arange(n, dtype=np.int64)
    counts = (np.ones(n, dtype=np.int64),) * 4
    x_up, P_up, *_ = update_kernel(x, P, z, np.ones(n), *counts, np.zeros(n, dtype=np.bool_),
                                   rows, z, np.ones(n), model.R, True, 31, 3)
    x_want, P_want = kalman_update(x, P, z, model)
    detections = Detections.from_points(x[:, :2] + rng.normal(size=(n, 2)) * 3.0)
    ints = np.zeros(n, dtype=np.int64)
    tracks = TrackSet(ints, x, P, np.ones(n), ints, ints, ints, ints, np.zeros(n, np.bool_))
    ti, dj, d2, *_ = gate_kernel(x, P, model.R, detections.positions, 9.0)
    pairs = gate_pairs(tracks, detections, model, 9.0, loops=False)
    # the packed frame's predict and update on the same tracks
    floats, ints = tracks.packed()
    packed = predict_packed_kernel(floats, model.F, model.Q)
    P0 = np.zeros((d, d))
    P0[:2, :2] = model.R
    up, *_ = update_initiate_kernel(floats, ints, tracks.confirmed, rows, rows, z, np.ones(n),
                                    P0, True, 5, 3, 3, 4.0, 1)
    # the packed frame's predict and gate on the priors, against gate_pairs' array form
    fused, fti, fdj, fd2, _, _ = predict_gate_kernel(floats, model.F, model.Q, model.R,
                                                     detections.positions, 9.0)
    prior = TrackSet(ints[:, 0], x_array, P_array, np.ones(n), *(ints[:, 0],) * 4,
                     np.zeros(n, np.bool_))
    prior_pairs = gate_pairs(prior, detections, model, 9.0, loops=False)
    return all(_same(a, b) for a, b in (
        (x_loop, x_array), (P_loop, P_array), (x_up, x_want), (P_up, P_want),
        (ti, pairs.track_index), (dj, pairs.detection_index), (d2, pairs.d2),
        (fused, packed), (fti, prior_pairs.track_index), (fdj, prior_pairs.detection_index),
        (fd2, prior_pairs.d2),
        (packed[:, :d], x_array), (packed[:, d:d + d * d], P_array.reshape(n, d * d)),
        (up[:, :d], x_want), (up[:, d:d + d * d], P_want.reshape(n, d * d))))


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    """The same shape and the same bytes (signed zeros apart, which ``==`` is not)."""
    return a.shape == b.shape and a.dtype == b.dtype and (
        np.ascontiguousarray(a).tobytes() == np.ascontiguousarray(b).tobytes())
