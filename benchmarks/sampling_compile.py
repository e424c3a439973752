"""What the sampling planner's compiled loops cost a fresh process before its first frame.

Starts ``--runs`` child processes with an empty numba cache folder (``NUMBA_CACHE_DIR``),
then ``--runs`` more on the cache the first one filled, and times in each: importing
ugv_planner.sampling_kernel (numba with it) and the first ``compiled()`` (compiling or
loading every loop and running the bit-for-bit probes), which ``SamplingPlanner`` calls
when it is built. Prints the medians; ``--csv`` writes them. Never asserted.

    python benchmarks/sampling_compile.py --runs 3 --csv compile.csv
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from statistics import median

sys.path.insert(0, str(Path(__file__).resolve().parent))
from baseline import write_csv  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CHILD = """
import json, time
t0 = time.perf_counter()
import ugv_planner.sampling_kernel as kernel
t1 = time.perf_counter()
on = kernel.compiled()
t2 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "first_call_s": t2 - t1, "compiled": on}))
"""


def child(cache: Path) -> dict[str, float]:
    """One fresh process's import and first-call times (s) on the cache folder ``cache``."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache),
           "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run([sys.executable, "-c", CHILD], env=env, check=True,
                          capture_output=True, text=True)
    out: dict[str, float] = json.loads(done.stdout.strip().splitlines()[-1])
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=3, help="processes per case (default: 3)")
    parser.add_argument("--csv", type=Path, default=None, help="write the rows to this CSV")
    args = parser.parse_args(argv)
    if args.runs < 1:
        parser.error(f"--runs: must be >= 1, got {args.runs}")
    rows = []
    with tempfile.TemporaryDirectory(prefix="cosim-numba-") as tmp:
        cold = []
        for k in range(args.runs):
            cold.append(child(Path(tmp) / f"cold-{k}"))  # each on an empty folder
        warm = [child(Path(tmp) / "cold-0") for _ in range(args.runs)]
    for case, runs in (("empty cache", cold), ("cached", warm)):
        rows.append({"case": case, "runs": len(runs),
                     "import_s": round(median(r["import_s"] for r in runs), 2),
                     "first_call_s": round(median(r["first_call_s"] for r in runs), 2),
                     "compiled": all(r["compiled"] for r in runs)})
        r = rows[-1]
        print(f"{case:>12}: import {r['import_s']:.2f} s, first compiled() "
              f"{r['first_call_s']:.2f} s ({r['runs']} processes, compiled: {r['compiled']})")
    if args.csv is not None:
        write_csv(args.csv, rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
