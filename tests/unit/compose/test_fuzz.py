"""A fixed-seed slice of the fuzz harness (benchmarks/fuzz.py runs 10,000 per kind)."""

from __future__ import annotations

from compose.study.fuzz import fuzz

CASES = 60


def test_no_entry_point_crashes_on_a_fixed_seed_slice() -> None:
    results = fuzz(CASES, seed_value=3)
    assert {r.entry for r in results} == {
        "codec.decode", "mavlink.parse", "scenario", "world_sim.commands",
        "ugv_planner.inbox", "uav_observer.inbox"}
    assert all(r.cases == CASES for r in results)
    assert {r.kind for r in results if r.entry == "world_sim.commands"} >= {
        "COMMAND_LONG floats", "COMMAND_INT floats"}
    crashes = {f"{r.entry}/{r.kind}": r.first_crash for r in results if r.crashes}
    assert crashes == {}
