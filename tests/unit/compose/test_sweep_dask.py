"""cosim sweep --executor dask: the same episodes.csv as local, and a lost worker costs
only its episodes."""

from __future__ import annotations

import os
import signal
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import pytest

from compose.study.sweep import Grid, run_sweep
from protocol.scenario import Scenario, load_scenario, with_overrides

distributed = pytest.importorskip("distributed")

ROOT = Path(__file__).resolve().parents[3]
GRID = Grid((("obstacles.count", (2, 5)), ("links.tracks.loss", (0.0, 0.2))))


@pytest.fixture(scope="module")
def base() -> Scenario:
    return with_overrides(load_scenario(ROOT / "compose" / "scenarios" / "paper.toml"),
                          {"sensor.perception": "tracker"})


@pytest.fixture(scope="module")
def local_csv(base: Scenario, tmp_path_factory: pytest.TempPathFactory) -> bytes:
    out = tmp_path_factory.mktemp("local")
    run_sweep(base, GRID, 6, out, workers=1)
    return (out / "episodes.csv").read_bytes()


def test_a_local_cluster_gives_the_local_episodes_byte_for_byte(
        base: Scenario, local_csv: bytes, tmp_path: Path) -> None:
    rows = run_sweep(base, GRID, 6, tmp_path, workers=2, executor="dask")
    assert len(rows) == 24
    assert (tmp_path / "episodes.csv").read_bytes() == local_csv


def test_a_worker_killed_mid_sweep_costs_only_its_episodes(
        base: Scenario, local_csv: bytes, tmp_path: Path) -> None:
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        # the workers' pids from a client of our own, closed before the sweep opens its
        # own: with both alive, a future's result once failed in the full suite with
        # "bound to a different event loop"
        with distributed.Client(cluster) as client:
            pids = client.run(os.getpid)
        killed: list[int] = []

        def kill_after_first(stream: Iterable[Any], total: int, _already: int
                             ) -> Iterator[Any]:
            for done, item in enumerate(stream, 1):
                if not killed:
                    victim = next(iter(pids.values()))
                    os.kill(victim, signal.SIGKILL)
                    killed.append(done)
                yield item

        rows = run_sweep(base, GRID, 6, tmp_path, workers=2, executor="dask",
                         scheduler=cluster.scheduler_address, progress=kill_after_first)
    assert killed
    assert killed[0] < len(rows)  # the kill came while episodes were still out
    assert (tmp_path / "episodes.csv").read_bytes() == local_csv


def test_an_unreachable_scheduler_leaves_no_folder(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    import socket

    from compose.cli.main import main
    from compose.study import sweep_dask

    monkeypatch.setattr(sweep_dask, "CONNECT_TIMEOUT", 1.0)
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "s"
    code = main(["sweep", str(ROOT / "compose" / "scenarios" / "paper.toml"), "--trials", "2",
                 "--obstacles", "1", "--no-progress", "--executor", "dask",
                 "--scheduler", f"tcp://127.0.0.1:{port}", "--out", str(out)])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert any("--scheduler" in line and "cannot reach" in line for line in err)
    assert not out.exists()
