"""A link fault of one's own: now and then a message is held up by a long spike of delay
(a radio's retry storm, a handover), on top of the link's built-in stages.

The whole fault is this class: a stage of the link's channel
(:class:`protocol.link_stages.Stage`). It gets each message's arrival time so far and
returns the new one (None would drop it), and draws from its own random stream, so adding
it leaves the link's loss and jitter draws as they were.

Use it on any link with the class's path (this folder on the path)::

    [links.tracks.faults."delay_spikes:DelaySpikes"]
    probability = 0.05
    spike = 0.5

or register it in a package's ``pyproject.toml`` and write its short name::

    [project.entry-points."uav_ugv_cosim.link_faults"]
    delay-spikes = "delay_spikes:DelaySpikes"
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from protocol.link_stages import Offer


class DelaySpikes:
    """With ``probability`` per message, ``spike`` seconds more delay."""

    drop_count = "lost"
    """Never used: this stage drops nothing."""
    reorders = False
    """A spiked message holds up the ones behind it (the channel keeps them in order)."""
    needs_size = False

    @dataclass(frozen=True, slots=True)
    class Params:
        probability: float = 0.05
        """Share of messages spiked, in [0, 1]."""
        spike: float = 0.5
        """Extra delay of a spiked message (s)."""

        def __post_init__(self) -> None:
            if not 0.0 <= self.probability <= 1.0:
                raise ValueError(f"probability: {self.probability!r} must be in [0, 1]")
            if self.spike < 0:
                raise ValueError(f"spike: {self.spike!r} must be >= 0")

    def __init__(self, params: DelaySpikes.Params, rng: np.random.Generator) -> None:
        self.params, self.rng = params, rng
        self.spiked = 0

    def pass_message(self, arrival: float, offer: Offer) -> float | None:
        # one draw per message, spiked or not: the pattern depends on the seed only
        if self.rng.random() < self.params.probability:
            self.spiked += 1
            return arrival + self.params.spike
        return arrival
