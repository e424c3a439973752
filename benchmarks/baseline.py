"""Run a benchmark against an older commit's code, side by side with this checkout's.

A benchmark that takes ``--baseline REF`` exports REF's packages (``git archive``) into a
temporary folder and runs itself twice as a child process with ``--json``: once with that
folder first on ``PYTHONPATH`` (the old code) and once with this checkout (the new code),
alternating ``rounds`` times so the machine's load falls on both alike. The benchmark
script itself is this checkout's in both runs; only the code it times differs. A
benchmark that serves chunks of its work (``--serve``) can instead run both sides at
once, chunk by chunk in turn (:func:`interleaved`): the finer the turns, the less a
slow spell of a shared machine favours one side.

Run on its own, it exports REF's packages into a folder, to time or read by hand:

    python benchmarks/baseline.py dc7604e --into /tmp/old
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import tarfile
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("protocol", "world_sim", "uav_observer", "ugv_planner", "compose")

Rows = list[dict[str, Any]]


def write_csv(path: Path, rows: Rows) -> None:
    """``rows`` as a CSV at ``path``, the columns in the first row's order."""
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def export_tree(ref: str, into: Path) -> Path:
    """REF's packages unpacked under ``into``; raises CalledProcessError on a bad ref."""
    archive = into / "tree.tar"
    subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", "-o", str(archive),
                    ref, *PACKAGES], check=True, capture_output=True)
    with tarfile.open(archive) as tar:
        tar.extractall(into / "tree", filter="data")
    return into / "tree"


def run_side(script: Path, tree: Path, argv: Sequence[str]) -> Rows:
    """The rows ``script --json argv`` prints with ``tree``'s code first on the path."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    done = subprocess.run([sys.executable, str(script), *argv, "--json"], env=env,
                          check=True, capture_output=True, text=True)
    rows: Rows = json.loads(done.stdout.strip().splitlines()[-1])
    return rows


def side_by_side(script: Path, ref: str, argv: Sequence[str], rounds: int,
                 key: Callable[[dict[str, Any]], tuple[Any, ...]]) -> list[tuple[Rows, Rows]]:
    """``rounds`` pairs of (old rows, new rows), the two sides alternating."""
    pairs = []
    with tempfile.TemporaryDirectory(prefix="cosim-baseline-") as tmp:
        tree = export_tree(ref, Path(tmp))
        for _ in range(rounds):
            old = run_side(script, tree, argv)
            new = run_side(script, ROOT, argv)
            if [key(r) for r in old] != [key(r) for r in new]:
                raise SystemExit("baseline: the two sides measured different cases")
            pairs.append((old, new))
    return pairs


def interleaved(script: Path, ref: str, argv: Sequence[str], chunks: int
                ) -> tuple[tuple[dict[str, Any], Rows], tuple[dict[str, Any], Rows]]:
    """Both sides at once as long-lived children, ``script argv --serve``, told in turn
    to run chunk k of their work, the side that goes first alternating: a slow spell of
    the machine (seconds to minutes on a shared VM) then falls on both sides alike,
    where whole alternating runs can each land in a different one. A child prints one
    JSON line when it is ready (its set-up) and one per chunk it runs, on stdout; it
    must print nothing else there. Returns (old, new), each (set-up line, chunk lines)."""
    with tempfile.TemporaryDirectory(prefix="cosim-baseline-") as tmp:
        tree = export_tree(ref, Path(tmp))
        children = [subprocess.Popen([sys.executable, str(script), *argv, "--serve"],
                                     env={**os.environ, "PYTHONPATH": str(path)},
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     text=True)
                    for path in (tree, ROOT)]
        try:
            ready = [_reply(child) for child in children]
            replies: tuple[Rows, Rows] = ([], [])
            for k in range(chunks):
                for side in ((0, 1) if k % 2 == 0 else (1, 0)):
                    child = children[side]
                    assert child.stdin is not None
                    child.stdin.write(f"{k}\n")
                    child.stdin.flush()
                    replies[side].append(_reply(child))
        finally:
            for child in children:
                if child.stdin is not None:
                    child.stdin.close()
                if child.wait(timeout=120) != 0:
                    raise SystemExit(f"baseline: a side exited {child.returncode}")
    return (ready[0], replies[0]), (ready[1], replies[1])


def _reply(child: subprocess.Popen[str]) -> dict[str, Any]:
    assert child.stdout is not None
    line = child.stdout.readline()
    if not line:
        raise SystemExit("baseline: a side ended before it answered (its stderr is above)")
    reply: dict[str, Any] = json.loads(line)
    return reply


def without(argv: Sequence[str], flags: Sequence[str]) -> list[str]:
    """``argv`` less each of ``flags`` and the values after it (the parent's own)."""
    out: list[str] = []
    skip = False
    for arg in argv:
        if arg.startswith("--"):
            skip = arg in flags
            if skip or any(arg.startswith(f + "=") for f in flags):
                continue
        if not skip:
            out.append(arg)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("ref", help="the commit (or branch, tag) whose packages to export")
    parser.add_argument("--into", type=Path, required=True,
                        help="an empty or new folder; the packages go in its tree/ folder")
    args = parser.parse_args(argv)
    args.into.mkdir(parents=True, exist_ok=True)
    try:
        tree = export_tree(args.ref, args.into)
    except subprocess.CalledProcessError:
        print(f"ref: {args.ref!r} is not a commit of {ROOT}", file=sys.stderr)
        return 2
    print(tree)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
