"""Fuzz every entry point that takes network or file input: 10,000 cases per message kind.

Entry points and inputs are in compose/study/fuzz.py (hypothesis, fixed seed): the codec, the
MAVLink parser and converters, the scenario loader, and each process shell's inbox
handler, world_sim's with COMMAND_LONG / COMMAND_INT frames holding any float32 (NaN,
infinities, subnormals, the largest) in every parameter as well. Prints one row per
entry point and kind (cases, crashes, seconds) and exits 1 if anything crashed. The
README quotes its figures.

    python benchmarks/fuzz.py [--cases 10000] [--seed 1]
"""

from __future__ import annotations

import argparse
import sys
import time

from compose.study.fuzz import FuzzResult, fuzz


def row(result: FuzzResult) -> None:
    crash = f"  first: {result.first_crash[:120]}" if result.crashes else ""
    print(f"| {result.entry} | {result.kind} | {result.cases} | {result.crashes} | "
          f"{result.seconds:.1f} |{crash}", flush=True)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", type=int, default=10_000, help="cases per kind (default: 10000)")
    p.add_argument("--seed", type=int, default=1,
                   help="hypothesis seed of every entry point (default: %(default)s)")
    args = p.parse_args()
    print("| entry point | message kind | cases | crashes | s |\n|---|---|---|---|---|")
    started = time.perf_counter()
    results = fuzz(args.cases, args.seed, report=row)
    total = sum(r.cases for r in results)
    crashes = sum(r.crashes for r in results)
    print(f"\n{total} cases over {len(results)} entry point x kind pairs, {crashes} crashes, "
          f"{time.perf_counter() - started:.0f} s")
    return 1 if crashes else 0


if __name__ == "__main__":
    sys.exit(main())
