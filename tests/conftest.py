"""Suite-wide settings: property tests are reproducible and never timed; the real flight log.

``derandomize`` makes hypothesis draw the same examples on every run (a failure on CI
reproduces locally), and no per-example deadline: machines are noisy, speed is measured
in benchmarks/, not asserted.
"""

import os
from pathlib import Path

import pytest
from hypothesis import settings

settings.register_profile("cosim", deadline=None, derandomize=True, print_blob=True)
settings.load_profile("cosim")


REAL_TLOG_ENV = "COSIM_REAL_TLOG"
REAL_TLOG_DEFAULT = (Path(__file__).resolve().parents[1] / ".." / "shared" / "data"
                     / "real-arducopter-flight-ubc-2018-09-17.tlog")


@pytest.fixture(scope="session")
def real_flight_log() -> Path:
    """The real ArduCopter .tlog: ``$COSIM_REAL_TLOG``, else ../shared/data/...; the tests
    that need it skip, saying both, where it is absent (it lives outside the repository)."""
    path = Path(os.environ.get(REAL_TLOG_ENV, REAL_TLOG_DEFAULT)).resolve()
    if not path.is_file():
        pytest.skip(f"real flight log {path} is absent: set {REAL_TLOG_ENV}=/path/to/"
                    f"{REAL_TLOG_DEFAULT.name} (default: ../shared/data/ beside the repository)")
    return path


INTEGRATION_DIR = Path(__file__).resolve().parent / "integration"


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Everything under tests/integration/ is ``integration``, so ``-m "not integration"``
    is the fast subset (unit, architecture, regression) whatever a new file forgets."""
    for item in items:
        if INTEGRATION_DIR in Path(str(item.fspath)).parents:
            item.add_marker(pytest.mark.integration)
