"""``cosim replay`` on damaged recordings: one line saying what is wrong, never a traceback.

Each kind of damage is made from one good recording. The documented exit codes: 0 when
something could be read (the first line says what was wrong and how much was
recovered), 2 when nothing could (one line on stderr naming the file and why).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from compose.cli.main import main
from compose.record.recorder import McapRecorder
from compose.record.replay import MAGIC, read_recording, walk
from protocol.codec import encode
from protocol.keys import RunKeys
from protocol.messages import EventKind, VehicleState, WorldEvent, WorldTruth
from protocol.scenario import Scenario

KEYS = RunKeys("damage-unit")
T0 = 1_800_000_000_000_000_000
"""A wall stamp of 2027 (ns): 1.8e9 s since the epoch."""
TICKS = 300


def truth(tick: int, stamp_ns: int) -> WorldTruth:
    return WorldTruth(tick, tick * 0.1, stamp_ns, (), VehicleState(0.01 * tick, 0.0),
                      VehicleState(5.0, 5.0, -12.0))


@pytest.fixture(scope="module")
def good(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    """A closed recording: scenario, frames (frame 0 unstamped, as the world's first),
    small chunks so that damage in the middle leaves chunks on both sides."""
    path = tmp_path_factory.mktemp("good") / "run.mcap"
    rec = McapRecorder(path, KEYS, chunk_size=2048, foxglove=False)
    rec.add_scenario(Scenario(), T0)
    for k in range(TICKS):
        rec.write(KEYS.world_truth, encode(truth(k, 0 if k == 0 else T0 + k * 100_000_000)),
                  T0 + k * 100_000_000 + 500)
    last = TICKS - 1
    rec.write(KEYS.world_events, encode(WorldEvent(last, last * 0.1, T0 + last * 100_000_000,
                                                   EventKind.GOAL_REACHED)), T0)
    rec.close()
    return path.read_bytes()


def _chunk(data: bytes, which: int) -> tuple[int, int]:
    """(record start, body start) of the ``which``-th chunk."""
    spans = [(start - 9, start) for opcode, start, _ in walk(data).spans if opcode == 0x06]
    return spans[which]


def flip(data: bytes, at: int, n: int = 4) -> bytes:
    return data[:at] + bytes(b ^ 0xFF for b in data[at:at + n]) + data[at + n:]


def _summary_start(data: bytes) -> int:
    return int.from_bytes(data[-8 - 20:-8 - 12], "little")


def _length(data: bytes, chunk: int, length: int) -> bytes:
    start, _ = _chunk(data, chunk)
    return data[:start + 1] + length.to_bytes(8, "little") + data[start + 9:]


DAMAGE: dict[str, tuple[Callable[[bytes], bytes], int, str]] = {
    "cut by 1 byte": (lambda d: d[:-1], 0, "bad tail"),
    "cut by half": (lambda d: d[:len(d) // 2], 0, "truncated inside"),
    "header flipped": (lambda d: flip(d, 9), 2, "claims"),
    "records flipped": (lambda d: flip(d, _chunk(d, 3)[1] + 60), 0, "skipped damaged 1 CHUNK"),
    "summary flipped": (lambda d: flip(d, _summary_start(d) + 20), 0, "fails its CRC"),
    "zero-filled hole": (lambda d: d[:_chunk(d, 2)[0] + 30] + bytes(3000)
                         + d[_chunk(d, 2)[0] + 3030:], 0, "unknown record opcode 0x00"),
    "bad footer": (lambda d: d[:-20] + b"\xff" * 20, 0, "bad tail"),
    "chunk length beyond the file": (lambda d: _length(d, 0, 1 << 40), 2, "claims"),
    "chunk length inside the file": (lambda d: _length(d, 2, 700), 0, "damaged"),
    "not an MCAP": (lambda d: b"hello, not a recording" + d[8:], 2, "not an MCAP file"),
    "empty": (lambda d: b"", 2, "empty file"),
}


@pytest.mark.parametrize("kind", sorted(DAMAGE))
def test_damaged_recordings_get_one_line_and_the_documented_exit_code(
        kind: str, good: bytes, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    damage, code, says = DAMAGE[kind]
    path = tmp_path / "damaged.mcap"
    path.write_bytes(damage(good))
    assert main(["replay", str(path)]) == code
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    if code == 0:
        first = out.splitlines()[0]
        assert says in first
        assert "recovered" in first or "truncated" in first
        assert "recovered every whole record" not in first or kind == "cut by half"
    else:
        assert err.strip().count("\n") == 0
        assert says in err
        assert str(path) in err


def test_a_directory_is_refused_in_one_line(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["replay", str(tmp_path)]) == 2
    assert "is a directory" in capsys.readouterr().err


def test_the_good_file_reads_clean_and_its_wall_duration_skips_unstamped_frames(
        good: bytes, tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    path.write_bytes(good)
    _, run = read_recording(path)
    # frames 1..299 are stamped 0.1 s apart; frame 0 (stamp 0) must not count from 1970
    assert run.wall_duration == pytest.approx((TICKS - 2) * 0.1, abs=1e-6)
    assert (run.damage, run.complete, len(run.truths)) == ("", True, TICKS)


def test_to_foxglove_of_a_truncated_file_writes_what_was_recovered(
        good: bytes, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path, out = tmp_path / "cut.mcap", tmp_path / "fox.mcap"
    path.write_bytes(good[:len(good) // 2])
    assert main(["replay", str(path), "--to-foxglove", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "Traceback" not in printed
    assert out.read_bytes().startswith(MAGIC)
    _, converted = read_recording(out)
    assert 0 < len(converted.truths) < TICKS
    assert converted.complete
    assert not converted.damage
