"""Tracked figures that got more than 20 % worse between two commits (asv results).

``OLD NEW`` compares two commits; ``--history`` compares every commit with results to
the previous one along ``--ref``'s first-parent history, so a step shows on the commit
that made it. ``--note`` prints each such commit's regressions as the text of a git note
(``git notes --ref=asv add -F - COMMIT`` attaches it; ``git log --notes=asv`` shows it
in the change's log entry). Exit 1 when anything regressed, so a check can fail on it.
A time is worse when it grows, a rate (frames/s, episodes/s) when it falls.

    python benchmarks/asv_regressions.py bdd2bd0 HEAD
    python benchmarks/asv_regressions.py --history [--threshold 0.2] [--note]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from asv_history import RESULTS, ROOT, Row, read, regressions  # noqa: E402


def text(found: list[tuple[Row, Row, float]], threshold: float) -> str:
    lines = [f"asv: {len(found)} figure(s) more than {threshold:.0%} worse than "
             f"{found[0][0].commit[:8]}:"] if found else []
    for old, new, worse in found:
        name = new.benchmark.removeprefix("cosim.") + (f" [{new.params}]" if new.params else "")
        lines.append(f"  {name}: {old.value:.4g} -> {new.value:.4g} {new.unit} "
                     f"({worse:+.0%} worse)")
    return "\n".join(lines)


def resolve(ref: str) -> str:
    done = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--verify", f"{ref}^{{commit}}"],
                          capture_output=True, text=True)
    if done.returncode != 0:
        print(f"commit: {ref!r} is not a commit of this repository", file=sys.stderr)
        raise SystemExit(2)
    return done.stdout.strip()


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("commits", nargs="*", metavar="COMMIT", help="OLD NEW")
    p.add_argument("--history", action="store_true",
                   help="every commit against the previous one with results")
    p.add_argument("--ref", default="HEAD", help="history to follow (default: HEAD)")
    p.add_argument("--threshold", type=float, default=0.2,
                   help="fraction worse that counts (default: %(default)s)")
    p.add_argument("--note", action="store_true",
                   help="with --history: print each regressed commit's git note text")
    p.add_argument("--results", type=Path, default=RESULTS, help="asv's results_dir")
    args = p.parse_args()
    if args.history == bool(args.commits) or (args.commits and len(args.commits) != 2):
        print("commits: give OLD NEW, or --history", file=sys.stderr)
        return 2
    if not args.threshold > 0:
        print(f"--threshold: {args.threshold} is not a positive fraction", file=sys.stderr)
        return 2
    rows = read(args.results, args.ref if args.history else resolve(args.commits[1]))
    if args.history:
        commits = list(dict.fromkeys(r.commit for r in rows))
        pairs = list(zip(commits, commits[1:], strict=False))
    else:
        pairs = [(resolve(args.commits[0]), resolve(args.commits[1]))]
        missing = [c for c in pairs[0] if c not in {r.commit for r in rows}]
        if missing:
            print(f"commit: no asv results for {missing[0][:8]} in {args.results} "
                  "(asv run it first)", file=sys.stderr)
            return 2
    any_found = False
    for old, new in pairs:
        found = regressions(rows, old, new, args.threshold)
        any_found |= bool(found)
        if found:
            print(f"{new[:8]}" + (" (git note)" if args.note else ""))
            print(text(found, args.threshold))
        elif not args.history:
            print(f"{new[:8]}: nothing more than {args.threshold:.0%} worse than {old[:8]}")
    if args.history and not any_found:
        print(f"no step of more than {args.threshold:.0%} in {len(pairs)} commits")
    return 1 if any_found else 0


if __name__ == "__main__":
    sys.exit(main())
