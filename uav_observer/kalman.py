"""Motion and measurement models of the tracker, built from filterpy.

State order is by derivative, ``(x, y, vx, vy)`` for the constant-velocity (CV) model and
``(x, y, vx, vy, ax, ay)`` for the constant-acceleration (CA) model, so the first four
entries are exactly the protocol's ``Track`` state and covariance block.

Process noise (filterpy ``Q_discrete_white_noise``, ``order_by_dim=False``):

- CV: discrete white-noise acceleration (piecewise-constant acceleration per frame) with
  standard deviation ``sigma_a = A``, the obstacles' acceleration limit
  (``obstacles.max_acceleration``, Eq. (4)). Bar-Shalom suggests 0.5 A .. A; the upper end
  because an obstacle's acceleration persists over a whole 1-3 s polynomial segment.
- CA: discrete Wiener-process acceleration; the acceleration's increment per frame has
  standard deviation ``A * dt / 1 s``: it may drift by about A within a second.

``tracker.process_noise`` multiplies A in both (1 by default).

Measurement noise: positions only, ``R = sigma^2 I`` with ``sigma`` the sensor's
``position_noise`` floored at :data:`MIN_POSITION_NOISE`, so a noise-free sensor still gives
a well-posed filter.

filterpy 2.0.0 notes: ``kinematic_kf(dim=2, ...)`` builds a wrong ``H`` (one row, two ones)
for any ``dim > 1``, so ``F`` comes from the 1-D ``kinematic_kf`` and ``H`` is written here;
``KalmanFilter.update(z, H=...)`` with a 1-D ``z`` corrupts ``x``'s shape
(docs/stack-notes.md, F1), so the reference filter is always fed (2, 1) columns.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from filterpy.common import Q_discrete_white_noise, kinematic_kf
from filterpy.kalman import KalmanFilter
from numpy.typing import NDArray

__all__ = [
    "MIN_POSITION_NOISE",
    "Kinematics",
    "MotionModel",
    "reference_filter",
    "reference_update",
]

FloatArray = NDArray[np.float64]

MIN_POSITION_NOISE = 1e-3
"""Floor (m) on the measurement noise standard deviation."""

_ORDER = {"cv": 1, "ca": 2}


@dataclass(frozen=True, slots=True, eq=False)
class MotionModel:
    """Matrices of one prediction step of length ``dt`` (s) and of the position measurement.

    ``F``, ``Q``: (d, d); ``H``: (2, d); ``R``: (2, 2); d = 4 (CV) or 6 (CA).
    """

    dt: float
    F: FloatArray
    Q: FloatArray
    H: FloatArray
    R: FloatArray
    measures_position: bool = field(init=False, repr=False)
    """H = [I 0]: the stages read ``H x``, ``P H^T`` and ``H P H^T`` as slices, which are
    the products' numbers exactly (a sum of one term and zeros), without their calls."""
    R_diagonal: FloatArray | None = field(init=False, repr=False)
    """diag(R) when R is diagonal (``K R`` is then ``K * diag(R)``, exactly), else None."""
    identity: FloatArray = field(init=False, repr=False)
    """I (d, d), for the update's I - K H."""

    def __post_init__(self) -> None:
        d = self.F.shape[0]
        object.__setattr__(self, "identity", np.eye(d))
        object.__setattr__(self, "measures_position",
                           bool(np.array_equal(self.H, np.eye(2, d))))
        diagonal = np.diag(self.R).copy()
        object.__setattr__(self, "R_diagonal",
                           diagonal if np.array_equal(self.R, np.diag(diagonal)) else None)

    @property
    def dim(self) -> int:
        """State dimension d."""
        return int(self.F.shape[0])


@dataclass(frozen=True, slots=True)
class Kinematics:
    """What fixes the models: the kind, the acceleration limit and the sensor noise."""

    model: Literal["cv", "ca"] = "cv"
    max_acceleration: float = 2.0
    """A (m/s²), Eq. (4)."""
    position_noise: float = 0.05
    """Sensor position noise standard deviation (m), before the floor."""
    process_noise: float = 1.0
    """The process noise is built on ``a = process_noise * max_acceleration``."""

    @property
    def dim(self) -> int:
        """State dimension: 4 (CV) or 6 (CA)."""
        return 2 * (_ORDER[self.model] + 1)

    @property
    def measurement_variance(self) -> float:
        """sigma^2 (m²) of each measured coordinate, floored."""
        return max(self.position_noise, MIN_POSITION_NOISE) ** 2

    def process_variance(self, dt: float) -> float:
        """The ``var`` handed to ``Q_discrete_white_noise`` for a step ``dt`` (s)."""
        a = self.max_acceleration * self.process_noise
        if self.model == "cv":
            # sigma_a = a: piecewise-constant white acceleration, (m/s²)²
            return a**2
        # acceleration increment per step: a * dt / (1 s), (m/s²)²
        return (a * dt) ** 2

    def motion_model(self, dt: float) -> MotionModel:
        """F, Q, H, R for a step of ``dt`` (s); dt <= 0 gives F = I, Q = 0."""
        order = _ORDER[self.model]
        d = self.dim
        H = np.zeros((2, d))
        H[0, 0] = H[1, 1] = 1.0
        R = np.eye(2) * self.measurement_variance
        if dt <= 0.0:
            return MotionModel(0.0, np.eye(d), np.zeros((d, d)), H, R)
        # 1-D kinematics [p, v(, a)] lifted to 2-D by derivative order: F = F_1d (x) I_2
        F_1d = np.asarray(kinematic_kf(1, order, dt=dt).F, dtype=np.float64)
        F = np.asarray(np.kron(F_1d, np.eye(2)), dtype=np.float64)
        Q = np.asarray(
            Q_discrete_white_noise(dim=order + 1, dt=dt, var=self.process_variance(dt),
                                   block_size=2, order_by_dim=False),
            dtype=np.float64,
        )
        return MotionModel(dt, F, Q, H, R)


def reference_filter(model: MotionModel, x0: FloatArray, P0: FloatArray) -> Any:
    """A filterpy ``KalmanFilter`` with ``model``'s matrices: the reference the tests use.

    ``x`` is held as a (d, 1) column, as filterpy expects.
    """
    kf = KalmanFilter(dim_x=model.dim, dim_z=2)
    kf.F = model.F.copy()
    kf.Q = model.Q.copy()
    kf.H = model.H.copy()
    kf.R = model.R.copy()
    kf.x = np.asarray(x0, dtype=np.float64).reshape(model.dim, 1)
    kf.P = np.asarray(P0, dtype=np.float64).copy()
    return kf


def reference_update(kf: Any, z: FloatArray, model: MotionModel) -> None:
    """``kf.update`` with ``z`` as a (2, 1) column (the filterpy 2.0.0 shape bug, F1)."""
    kf.update(np.asarray(z, dtype=np.float64).reshape(2, 1), R=model.R, H=model.H)
