"""Hand-built frames for the planner tests, offered as fixtures (``feed``, ``mover``):
the suite runs with ``--import-mode=importlib``, so test modules cannot import this file.

The robot drives straight at the waypoint at the planner's speed and stands at the
origin on the last frame; each obstacle moves at constant velocity and is at ``final``
on the last frame. With the default waypoint (10, -0.5), region II is the quadrant
x >= 0, y <= 0, so an obstacle ahead and left of the path (y > 0) is in region I.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import pytest

from protocol.messages import (
    PlanState,
    Track,
    TrackList,
    TrackStatus,
    VehicleState,
    VelocityCommand,
)
from ugv_planner import Planner

TARGET = (10.0, -0.5)
DT = 0.1


@dataclass(frozen=True)
class Mover:
    """An obstacle at ``final`` on the last frame, moving at ``velocity``."""

    id: int
    final: tuple[float, float]
    velocity: tuple[float, float] = (0.0, 0.0)
    radius: float = 0.25
    status: TrackStatus = TrackStatus.CONFIRMED

    def at(self, back: float) -> Track:
        """The track ``back`` seconds before the last frame."""
        x = self.final[0] - self.velocity[0] * back
        y = self.final[1] - self.velocity[1] * back
        return Track(self.id, x, y, self.velocity[0], self.velocity[1], (0.0,) * 16,
                     self.radius, self.status)


def robot_at(back: float, target: tuple[float, float] = TARGET, speed: float = 2.0) -> VehicleState:
    """The robot ``back`` seconds before it reaches the origin driving at ``target``."""
    norm = math.hypot(*target)
    return VehicleState(-target[0] / norm * speed * back, -target[1] / norm * speed * back)


Frame = tuple[VelocityCommand, PlanState]
Feed = Callable[..., Frame]


def feed_frames(planner: Planner, movers: Sequence[Mover], frames: int = 4,
                target: tuple[float, float] = TARGET, first_tick: int = 0) -> Frame:
    """Feed ``frames`` frames ending with the robot at the origin; return the last output."""
    out: Frame | None = None
    for k in range(frames):
        back = (frames - 1 - k) * DT
        tick = first_tick + k
        t = tick * DT
        tracks = TrackList(tick, t, 0, tuple(m.at(back) for m in movers))
        out = planner.plan(tracks, robot_at(back, target), tick, t)
    assert out is not None
    return out


@pytest.fixture
def feed() -> Feed:
    """:func:`feed_frames` as a fixture."""
    return feed_frames


@pytest.fixture
def mover() -> type[Mover]:
    """The :class:`Mover` class, to build obstacles in a test."""
    return Mover
