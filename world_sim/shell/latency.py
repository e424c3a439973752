"""Truth-to-setpoint latency as world_sim sees it: frame k out, the setpoint for k in.

This is the whole loop (truth -> observer -> tracks -> planner -> setpoint) measured on
one clock, so no cross-process clock sync is needed. Logged at exit for benchmarks.
"""

from __future__ import annotations

import statistics
import time

__all__ = ["LatencyLog"]

KEEP = 64
"""Frames whose publication time is kept while waiting for their setpoint."""


class LatencyLog:
    """Publication times of recent frames and the delays of their first setpoints."""

    def __init__(self) -> None:
        self._published: dict[int, float] = {}
        self.delays: list[float] = []
        self.ticks: list[int] = []
        self._start = self._last = 0.0
        self.frames = 0

    def published(self, tick: int) -> None:
        now = time.perf_counter()
        self._published[tick] = now
        if not self.frames:
            self._start = now
        self._last = now
        self.frames += 1
        if len(self._published) > KEEP:
            del self._published[min(self._published)]

    def answered(self, tick: int) -> None:
        sent = self._published.pop(tick, None)
        if sent is not None:
            self.delays.append(time.perf_counter() - sent)
            self.ticks.append(tick)

    def summary(self) -> str:
        """One log line: frames per second and truth-to-setpoint median / p99 (ms)."""
        wall = max(self._last - self._start, 1e-9)  # first to last frame out
        if len(self.delays) < 2:
            return f"latency: {self.frames} frames, too few setpoints to measure"
        q = statistics.quantiles(self.delays, n=100, method="inclusive")
        worst = sorted(zip(self.delays, self.ticks, strict=True), reverse=True)[:3]
        return (f"latency: frames={self.frames} frames_per_s={self.frames / wall:.1f} "
                f"truth_to_setpoint_ms median={statistics.median(self.delays) * 1e3:.3f} "
                f"p99={q[98] * 1e3:.3f} n={len(self.delays)} worst(ms@tick)="
                + ",".join(f"{d * 1e3:.1f}@{k}" for d, k in worst))
