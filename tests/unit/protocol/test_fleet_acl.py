"""The ACL of a fleet: each vehicle's process may put only its own vehicle's keys.

A fleet's vehicle identities come from the run's certificate folder (one per vehicle
process, protocol.shell.certs.vehicle_identities); a folder of a one-vehicle run gives
none, and the ACL is exactly the one-vehicle ACL.
"""

from __future__ import annotations

from pathlib import Path

import zenoh

from protocol.shell.certs import IDENTITIES, vehicle_identities
from protocol.shell.session import access_control


def _puts(acl: dict[str, object], identity: str) -> list[str]:
    owned = next(p["rules"] for p in acl["policies"]  # type: ignore[attr-defined]
                 if p["subjects"] == [identity])
    return [k for r in acl["rules"] if r["id"] in owned  # type: ignore[attr-defined]
            and "put" in r["messages"] for k in r["key_exprs"]]


def _may_put(acl: dict[str, object], identity: str, key: str) -> bool:
    return any(zenoh.KeyExpr(e).intersects(zenoh.KeyExpr(key)) for e in _puts(acl, identity))


def test_a_planner_may_put_only_its_own_ugvs_command_key() -> None:
    acl = access_control((*IDENTITIES, "ugv_planner-a", "ugv_planner-b", "uav_observer-w"))
    assert _may_put(acl, "ugv_planner-a", "cosim/r/ugv/a/mavlink/command")
    assert _may_put(acl, "ugv_planner-a", "cosim/r/ugv/a/plan")
    assert not _may_put(acl, "ugv_planner-a", "cosim/r/ugv/b/mavlink/command")
    assert not _may_put(acl, "ugv_planner-a", "cosim/r/ugv/mavlink/command")
    assert _may_put(acl, "uav_observer-w", "cosim/r/uav/w/tracks")
    assert not _may_put(acl, "uav_observer-w", "cosim/r/uav/x/tracks")
    assert _may_put(acl, "world_sim", "cosim/r/ugv/b/mavlink/telemetry")


def test_without_fleet_identities_the_acl_is_the_one_vehicle_acl() -> None:
    acl = access_control(IDENTITIES)
    assert not _may_put(acl, "world_sim", "cosim/r/ugv/b/mavlink/telemetry")
    assert _may_put(acl, "world_sim", "cosim/r/ugv/mavlink/telemetry")


def test_the_vehicle_identities_are_those_of_the_folders_certificates(tmp_path: Path) -> None:
    for name in ("ca", "world_sim", "ugv_planner", "ugv_planner-a", "uav_observer-w",
                 "recorder-x"):
        (tmp_path / f"{name}.pem").write_text("")
    assert vehicle_identities(tmp_path) == ("uav_observer-w", "ugv_planner-a")
