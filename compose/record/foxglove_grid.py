"""The drone's map (``uav/map``) as a Foxglove ``foxglove.Grid`` channel, ``/uav/map``.

A view of the map message, as the other Foxglove channels are of theirs
(compose.record.foxglove_channels): one grid per published map, in the ``ned`` frame,
its corner at the map's ``origin``, cells ``resolution`` square. The map's cells are
indexed (i along x, j along y); a Foxglove grid is row-major with rows along its y axis,
so the grid's row j holds the map's cells (:, j). Each cell packs two ``uint8`` fields:
``occupied`` (1 where the drone believes the cell occupied) and ``known`` (1 where it has
seen the cell ``mapping.min_looks`` times), so the app can colour by either.
"""

from __future__ import annotations

import logging

import numpy as np
from foxglove.messages import (
    Grid,
    PackedElementField,
    PackedElementFieldNumericType,
    Pose,
    Quaternion,
    Timestamp,
    Vector2,
    Vector3,
)
from numpy.typing import NDArray

from compose.record.foxglove_channels import Out, Topic
from compose.record.recorder import sim_ns
from protocol.codec import decode
from protocol.errors import ProtocolError
from protocol.maps import OccupancyMap, unpack_cells

__all__ = ["GRID", "GRID_TOPIC", "grid_of", "map_outs", "read_grid"]

log = logging.getLogger(__name__)

GRID_TOPIC = "/uav/map"
_SCHEMA = Grid.get_schema()
GRID = Topic(GRID_TOPIC, "protobuf", _SCHEMA.name, _SCHEMA.encoding, bytes(_SCHEMA.data))
"""The grid channel's description (registered beside compose.record.foxglove_channels.TOPICS)."""
FIELDS = ("occupied", "known")
"""The fields of a cell, one byte each, in this order."""


def grid_of(m: OccupancyMap, frame_id: str = "ned") -> Grid:
    """The Foxglove grid of map ``m`` (module docstring)."""
    nx, ny = m.shape
    cells = np.stack([unpack_cells(m.occupied, m.shape), unpack_cells(m.known, m.shape)],
                     axis=-1).astype(np.uint8)  # (nx, ny, 2)
    # Foxglove rows run along y: row j, column i is the map's cell (i, j).
    data = np.ascontiguousarray(cells.transpose(1, 0, 2)).tobytes()
    ns = sim_ns(m.t)
    return Grid(
        timestamp=Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000),
        frame_id=frame_id,
        pose=Pose(position=Vector3(x=float(m.origin[0]), y=float(m.origin[1]), z=0.0),
                  orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)),
        column_count=nx, cell_size=Vector2(x=m.resolution, y=m.resolution),
        row_stride=nx * len(FIELDS), cell_stride=len(FIELDS),
        fields=[PackedElementField(name=name, offset=k,
                                   type=PackedElementFieldNumericType.Uint8)
                for k, name in enumerate(FIELDS)],
        data=data)


def map_outs(payload: bytes) -> list[Out]:
    """The grid of a ``uav/map`` payload, for a Foxglove sink; none (logged) if it does not
    decode or its cells do not fit its shape."""
    try:
        m = decode(payload, OccupancyMap)
        grid = grid_of(m)
    except (ProtocolError, ValueError) as exc:
        log.warning("uav/map: no grid drawn: %s", exc)
        return []
    return [Out(GRID_TOPIC, grid.encode(), sim_ns(m.t))]


def read_grid(data: bytes) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """An encoded grid back as the map's ``(occupied, known)`` cells ``(nx, ny)``: reads
    the two fields of ``foxglove.Grid`` it needs from the protobuf wire format
    (``column_count`` = 4, fixed32; ``data`` = 9, bytes), for readers without protobuf."""
    fields = _wire_fields(data)
    columns = int.from_bytes(fields[4], "little")
    raw = np.frombuffer(fields[9], dtype=np.uint8).reshape(-1, columns, len(FIELDS))
    cells = raw.transpose(1, 0, 2).astype(bool)
    return cells[..., 0], cells[..., 1]


def _wire_fields(data: bytes) -> dict[int, bytes]:
    """The last value of each top-level field (varints as their bytes)."""
    out: dict[int, bytes] = {}
    i = 0

    def varint() -> int:
        nonlocal i
        value = shift = 0
        while True:
            byte = data[i]
            i += 1
            value |= (byte & 0x7F) << shift
            shift += 7
            if byte < 0x80:
                return value

    while i < len(data):
        key = varint()
        number, wire = key >> 3, key & 7
        size = {1: 8, 5: 4}.get(wire)
        if wire == 0:
            out[number] = varint().to_bytes(8, "little")
            continue
        if wire == 2:
            size = varint()
        if size is None:
            raise ValueError(f"protobuf wire type {wire} of field {number} is not read here")
        out[number], i = data[i:i + size], i + size
    return out
