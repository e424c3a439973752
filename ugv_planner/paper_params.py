"""``[planner.params]`` of the paper's planner (Sec. II-A): its knobs, typed and checked.

The paper's planner is a plug-in like every other: what only it uses lives here, not in
``[planner]``, which keeps what every planner shares (``name``, ``speed``, ``params``).
Checks that need the rest of the scenario (the robot's radius, the drone's footprint) are
:meth:`PaperParams.check_scenario`, which the registry calls when it builds the planner.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from protocol.scenario import Scenario
from ugv_planner.params import check_bounds

__all__ = ["AUTO_FALLBACK", "PaperParams"]

AUTO_FALLBACK = 3.0
"""r_ca (m) of ``critical_radius = "auto"`` before any density estimate: the fixed default."""


@dataclass(frozen=True, slots=True)
class PaperParams:
    """``[planner.params]`` of ``paper``."""

    critical_radius: float | Literal["auto"] = 3.0
    """r_ca (m): obstacles farther than this from the robot are not considered (Sec. II-A 1);
    the paper's Fig. 5 sweeps it from 2 to 6 m. ``"auto"``: chosen from the drone's density
    estimate with the Fig. 5 table (ugv_planner.critical_radius.paper_table), as the paper
    prescribes; ``AUTO_FALLBACK`` until the first estimate arrives. Needs the drone's
    density: ``uav.mode = "survey"`` or ``mapping.enabled``."""
    safe_zone_distance: float = 0.5
    """d_sz (m): r_osz = r_obstacle + d_sz. The paper leaves it free (>= r_robot / 2); 0.5 =
    2 r_robot leaves r_robot of clearance beyond contact, chosen by the study in
    docs/paper.md (success against time to goal)."""
    approach: Literal["intended", "literal"] = "intended"
    """How "approaching" is judged (docs/paper.md step 2): against the robot's intended
    motion, or by the change of distance over the last frames (the letter of the paper)."""
    track_input: Literal["state", "measured"] = "state"
    """``state``: positions and velocities of the (filtered) track state; ``measured``:
    each track's last raw detection (``Track.measurement``) and no velocity, so the
    effect of the cubic extrapolation on sensor noise can be measured."""
    case_2_side: Literal["target", "away"] = "target"
    """Case 2's perpendicular: ``target``, the one closer to the target direction (the
    paper, as docs/paper.md reads it); ``away``, the one opposite to the obstacle's motion
    across the line of sight (falls back to ``target`` when that motion is slow)."""
    latency_compensation: bool = False
    """Predict each track from its sensor frame to now with its velocity (constant
    velocity) before it enters the observation memory; not in the paper. Needs
    ``track_input = "state"`` (raw detections carry no velocity)."""
    static_speed: float = 0.05
    """An obstacle slower than this over its stored samples is static (m/s): case 3
    rather than 4, so a detour takes the shorter side."""
    hold_targets: bool = False
    """Hold a detour's intermediate target until it is reached (not the paper's: it decides
    afresh each frame); off by default, chosen by the study in docs/paper.md."""
    target_tolerance: float = 0.2
    """A held intermediate target is reached when the centre is this close (m)."""

    def __post_init__(self) -> None:
        check_bounds(self, positive=("target_tolerance",) if self.auto else (
                         "critical_radius", "target_tolerance"),
                     non_negative=("safe_zone_distance", "static_speed"))
        if self.latency_compensation and self.track_input != "state":
            raise ValueError(f'latency_compensation: True needs track_input = "state", not '
                             f"{self.track_input!r} (raw detections carry no velocity to "
                             "predict with)")

    @property
    def auto(self) -> bool:
        """``critical_radius = "auto"``."""
        return self.critical_radius == "auto"

    @property
    def radius(self) -> float:
        """r_ca as a number (m): the planner resolves ``"auto"`` before its first step."""
        if isinstance(self.critical_radius, str):
            raise ValueError('critical_radius: "auto" is not resolved to a radius yet')
        return self.critical_radius

    def check_scenario(self, scenario: Scenario) -> None:
        """Raise ``ValueError("<key>: ...")`` for a knob the rest of the scenario rules out."""
        if self.auto:
            self._check_auto(scenario)
            return
        self._check_radius(scenario, self.radius)

    def _check_auto(self, scenario: Scenario) -> None:
        from ugv_planner.critical_radius import paper_table  # the table loads only for auto

        if scenario.uav.mode != "survey" and not scenario.mapping.enabled:
            raise ValueError('critical_radius: "auto" needs the drone\'s density estimate: '
                             'set uav.mode = "survey" or mapping.enabled = true')
        for radius in (AUTO_FALLBACK, *paper_table().radii.tolist()):
            self._check_radius(scenario, radius)

    def _check_radius(self, scenario: Scenario, radius: float) -> None:
        r = scenario.ugv.radius
        if radius < r:
            raise ValueError(f"critical_radius: {radius!r} must be >= ugv.radius "
                             f"({r}) (Sec. II-A: r_robot <= r_ca)")
        if self.safe_zone_distance < r / 2:
            raise ValueError(f"safe_zone_distance: {self.safe_zone_distance!r} must be >= "
                             f"ugv.radius / 2 ({r / 2}) (Sec. II-A)")
        c = scenario.sensor
        if (c.perception == "tracker" and c.footprint == "circle"
                and radius > c.sensing_radius):
            raise ValueError(f"critical_radius: {radius!r} must be <= "
                             f"sensor.sensing_radius ({c.sensing_radius}) with the tracker's "
                             "circular footprint: the drone cannot see the whole critical area")
