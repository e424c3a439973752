"""A fleet scenario is refused by the processes in one line, never run as one robot.

world_sim as a process simulates one UGV; started on a fleet file it would silently drop
every robot but the single ``[ugv]``. It exits 2 naming what to run instead, and so does
``cosim up``.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
FLEET = ROOT / "compose" / "scenarios" / "fleet.toml"


def test_world_sim_refuses_a_fleet(run_name: str) -> None:
    done = subprocess.run([sys.executable, "-c", "import sys; from world_sim.process import main; "
                           "sys.exit(main(sys.argv[1:]))", "--scenario", str(FLEET),
                           "--run", run_name], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2, done.stderr
    assert "is a fleet scenario" in done.stderr
    assert "in-process" in done.stderr


def test_cosim_up_refuses_a_fleet() -> None:
    done = subprocess.run([sys.executable, "-m", "compose", "up", str(FLEET)],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2, done.stderr
    assert "is a fleet scenario" in done.stderr
