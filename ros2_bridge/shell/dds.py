"""The bridge's DDS participant: one writer per published topic, readers of /cmd_vel.

Discovery and interfaces come from Cyclone DDS's own configuration (``CYCLONEDDS_URI``),
as for any ROS 2 node using rmw_cyclonedds; docs/ros2.md has a loopback-only one. A
/cmd_vel flood is bounded by the readers' keep-last history (what the bridge has not
taken is overwritten in DDS) and by ``TAKE_MAX`` samples per read.
"""

from __future__ import annotations

import time
from typing import Any

from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic as DdsTopic

from ros2_bridge.commander import CmdVel
from ros2_bridge.msgs import Twist, TwistStamped
from ros2_bridge.topics import CMD_VEL, PUBLISHED, qos_of

__all__ = ["TAKE_MAX", "DdsSide"]

NS = 1_000_000_000
TAKE_MAX = 64
"""/cmd_vel samples taken per read, per type."""


class DdsSide:
    """The participant on ``domain`` with the bridge's writers and /cmd_vel readers."""

    def __init__(self, domain: int, command: bool) -> None:
        self.participant = DomainParticipant(domain)
        self.writers: dict[str, DataWriter[Any]] = {}
        for name, topic in PUBLISHED.items():
            dds_topic: DdsTopic[Any] = DdsTopic(self.participant, topic.dds, topic.type,
                                                qos=qos_of(topic))
            self.writers[name] = DataWriter(self.participant, dds_topic, qos=qos_of(topic))
        self.readers: list[DataReader[Any]] = []
        if command:
            for topic in CMD_VEL:
                reader_topic: DdsTopic[Any] = DdsTopic(self.participant, topic.dds, topic.type)
                self.readers.append(DataReader(self.participant, reader_topic,
                                               qos=qos_of(topic)))

    def write(self, name: str, sample: Any) -> None:
        self.writers[name].write(sample)

    def matched(self, name: str) -> int:
        """Readers matched with the writer of topic ``name``."""
        return len(self.writers[name].get_matched_subscriptions())

    def wait_matched(self, names: list[str], readers: int, timeout: float,
                     stopped: Any) -> bool:
        """Wait until every topic of ``names`` has ``readers`` matched readers."""
        deadline = time.monotonic() + timeout
        while not all(self.matched(n) >= readers for n in names):
            if time.monotonic() > deadline or stopped():
                return False
            time.sleep(0.01)  # discovery has no event this loop could block on cheaply
        return True

    def take_cmd_vel(self) -> list[CmdVel]:
        """The /cmd_vel twists that arrived since the last call, oldest first."""
        taken: list[CmdVel] = []
        for reader in self.readers:
            for sample in reader.take(N=TAKE_MAX):
                stamped = isinstance(sample, TwistStamped)
                twist = sample.twist if stamped else sample
                stamp = sample.header.stamp if stamped else None
                stamp_ns = 0 if stamp is None else int(stamp.sec) * NS + int(stamp.nanosec)
                if isinstance(twist, Twist):
                    taken.append(CmdVel(float(twist.linear.x), float(twist.linear.y),
                                        float(twist.angular.z), stamp_ns))
        return taken

    def flush(self, timeout: float) -> None:
        """Wait until the matched reliable readers acknowledged what was written."""
        for writer in self.writers.values():
            writer.wait_for_acks(int(timeout * 1e9))
