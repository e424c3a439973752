"""``ugv-planner --vehicle-link URL``: the vehicle on a real MAVLink link instead of Zenoh.

The planner then reads its own telemetry from the link (HEARTBEAT, LOCAL_POSITION_NED,
ATTITUDE, COMMAND_ACK of system 1 component 1, the rover; other systems on the link,
such as world_sim's UAV, are skipped) and sends arm, mode and setpoints there. Frames
are grouped as world_sim groups them on Zenoh (a position with the newest attitude), so
:class:`~ugv_planner.shell.link.UgvLink` treats both transports alike. A heartbeat
missing for HEARTBEAT_LOSS s is a stop; a link that never delivers is warned about.

pymavlink's ``mavutil`` is imported here only (process-wide side effects, docs/
stack-notes.md M1-M3; harmless in the planner, which spawns nothing).
"""

from __future__ import annotations

import logging
import time
from typing import Any

from protocol.errors import CosimError
from protocol.mavlink import UGV_SYSTEM, check_link_url
from protocol.shell.silence import LinkSilence

__all__ = ["HEARTBEAT_LOSS", "VehicleLink"]

HEARTBEAT_LOSS = 3.0
"""Seconds (wall time) without the vehicle's HEARTBEAT after which the planner stops it."""
TELEMETRY = frozenset(("HEARTBEAT", "LOCAL_POSITION_NED", "ATTITUDE", "COMMAND_ACK",
                       "STATUSTEXT"))
RECEIVE_MAX = 256


class VehicleLink:
    """One live MAVLink link to the vehicle: grouped telemetry in, frames out."""

    def __init__(self, url: str, log: logging.Logger) -> None:
        from pymavlink import mavutil  # lazy: see the module docstring

        self.url, self.log = check_link_url(url), log
        try:
            self._conn = mavutil.mavlink_connection(url, dialect="common")
        except OSError as exc:
            raise CosimError(f"--vehicle-link {url}: {exc.strerror or exc}") from None
        self._conn.mav.robust_parsing = True
        self._attitude: Any = None
        self.silence = LinkSilence(f"--vehicle-link {url}", log)
        self.heartbeat_at: float | None = None
        self.other_systems = 0
        self._lost_logged = False

    def send(self, frames: bytes) -> None:
        self._conn.write(frames)

    def poll(self) -> list[list[Any]]:
        """The rover's messages since the last call, grouped as on Zenoh."""
        groups: list[list[Any]] = []
        for _ in range(RECEIVE_MAX):
            msg = self._conn.recv_msg()
            if msg is None:
                break
            kind = msg.get_type()
            if kind not in TELEMETRY:
                continue
            if (msg.get_srcSystem(), msg.get_srcComponent()) != (UGV_SYSTEM, 1):
                self.other_systems += 1
                continue
            self.silence.heard()
            if kind == "STATUSTEXT":
                self.log.warning("vehicle says: %s", msg.text)
            elif kind == "ATTITUDE":
                self._attitude = msg
            elif kind == "LOCAL_POSITION_NED" and self._attitude is not None:
                groups.append([msg, self._attitude])
            else:
                groups.append([msg])
            if kind == "HEARTBEAT":
                self.heartbeat_at = time.monotonic()
        self.silence.check()
        return groups

    def heartbeat_lost(self) -> bool:
        """No HEARTBEAT for HEARTBEAT_LOSS s (since the link opened, if none ever came)."""
        last = self.heartbeat_at if self.heartbeat_at is not None else self.silence.opened
        lost = time.monotonic() - last > HEARTBEAT_LOSS
        if lost and not self._lost_logged:
            self.log.warning("vehicle heartbeat lost for %.0f s on %s: commanding a stop",
                             HEARTBEAT_LOSS, self.url)
        elif not lost and self._lost_logged:
            self.log.info("vehicle heartbeat back on %s", self.url)
        self._lost_logged = lost
        return lost

    def close(self) -> None:
        self._conn.close()
