"""The drone's survey in the in-process runner: map and density beside the tracks.

Frame k, as the processes do it in lockstep: the observer's :class:`Surveyor` senses the
terrain with the pose it holds and counts the frame's tracks; on a map beat it publishes
the map (and the density once finite); a planner on the drone's map
(:class:`~ugv_planner.drone_path.DroneMapPlanner`) takes the map before it plans frame k,
as the ``ugv-planner`` process waits for the beat's map before planning that frame.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from protocol.messages import ObstacleTruth, TrackList, VehicleState, WorldTruth
from protocol.scenario import Scenario
from protocol.terrain import TerrainMap
from uav_observer.survey import Surveyor
from ugv_planner.drone_path import DroneMapPlanner
from ugv_planner.planner import Capability
from ugv_planner.registry import capabilities_of, find_planner, make_planner_on

if TYPE_CHECKING:
    from compose.run.inprocess import Recording

__all__ = ["build_planner", "mapping_metrics", "survey_frame", "true_density"]


def build_planner(scenario: Scenario, terrain: TerrainMap) -> Any:
    """The drone-map planner with ``global_path.map = "drone"``, else the planner on the
    true map (raises ``NoGlobalPath``). A planner that searches the world's future (the
    oracle, ``Capability.SOLVABLE``) always plans on the world itself: its "solvable" is
    the world's, whatever map the others are given."""
    solvable = Capability.SOLVABLE in capabilities_of(find_planner(scenario.planner.name))
    if scenario.global_path.map == "drone" and not solvable:
        return DroneMapPlanner(scenario, privileged=True)
    return make_planner_on(scenario, terrain, privileged=True)


def survey_frame(survey: Surveyor, planner: Any,
                 sensed: tuple[tuple[ObstacleTruth, ...], VehicleState] | None,
                 tracks: TrackList, truth: WorldTruth, rec: Recording | None) -> None:
    """One frame of the survey (module docstring)."""
    out = survey.update(None if sensed is None else sensed[1], tracks, truth.tick, truth.t)
    if out.map is not None and hasattr(planner, "see_map"):
        planner.see_map(out.map)
    if out.density is not None and hasattr(planner, "see_density"):
        planner.see_density(out.density)
    if rec is not None:
        if out.map is not None:
            rec.maps.append(out.map)
        if out.density is not None:
            rec.densities.append(out.density)


def true_density(scenario: Scenario, survey: Surveyor) -> float:
    """Obstacles per free m² of the true map (the free cells of the survey's grid)."""
    free = float((~survey.truth).sum()) * scenario.mapping.resolution**2
    return scenario.obstacles.count / free if free > 0.0 else math.nan


def mapping_metrics(scenario: Scenario, survey: Surveyor, planner: Any) -> dict[str, float]:
    """The episode's map and density figures (``EpisodeResult.mapping``): the map as last
    published (cells seen ``mapping.min_looks`` times) against the true cells."""
    occupied, known = survey.published_cells()
    agree = occupied[known] == survey.truth[known]
    density = survey.last_density
    out = {"map_coverage": float(known.mean()),
           "map_agreement": float(agree.mean()) if agree.size else math.nan,
           "true_density": true_density(scenario, survey),
           "density": math.nan if density is None else density.value,
           "density_error": math.nan if density is None else density.error}
    radius = getattr(planner, "critical_radius", None)
    if isinstance(planner, DroneMapPlanner):
        out["replans"] = float(planner.replans)
        radius = planner.critical_radius
    if radius is not None:
        out["critical_radius"] = float(radius)
    return out
