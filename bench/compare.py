"""Two checkouts side by side in one run: ``python bench/compare.py --before DIR [--rounds N] [--quick]``.

For a refactor, the question is "is anything slower?", and on a shared machine the answer is only
worth something when both trees are measured in the same minutes. Each round runs every chosen
bench module once per tree, in separate processes (a tree's own ``rig`` and ``bench``), alternating
which tree goes first; the table gives the median of the rounds per tree and the ratio after/before.
``DIR`` is a checkout of the earlier revision, e.g. ``git worktree add /tmp/before HEAD~5``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

from bench_loop import fmt  # noqa: E402

MODULES = ("bench_loop", "bench_log", "bench_emfs", "bench_fhev", "bench_codec")
_CHILD = (
    "import json, sys; sys.path[:0] = [sys.argv[1] + '/bench', sys.argv[1]]; "
    "import importlib; m = importlib.import_module(sys.argv[2]); "
    "print('\\n@@' + json.dumps(m.run(quick=sys.argv[3] == '1')))"
)


def run_module(tree: Path, module: str, quick: bool) -> list[dict[str, Any]]:
    """One bench module in its own process on ``tree``; its rows."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    out = subprocess.run([sys.executable, "-c", _CHILD, str(tree), module, "1" if quick else "0"],
                         cwd=tree, env=env, capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise SystemExit(f"compare: {module} failed on {tree}: {out.stderr.strip().splitlines()[-1:]}")
    rows: list[dict[str, Any]] = json.loads(out.stdout.rsplit("\n@@", 1)[1])
    return rows


def median_rows(runs: list[list[dict[str, Any]]]) -> dict[str, dict[str, Any]]:
    """Per case (first column), per numeric column: the median over the runs."""
    out: dict[str, dict[str, Any]] = {}
    for rows in runs:
        for r in rows:
            key = str(next(iter(r.values())))
            slot = out.setdefault(key, {})
            for col, v in list(r.items())[1:]:
                if isinstance(v, int | float) and not isinstance(v, bool):
                    slot.setdefault(col, []).append(float(v))
    return {case: {c: statistics.median(vs) for c, vs in cols.items()} for case, cols in out.items()}


def table(module: str, before: dict[str, dict[str, Any]], after: dict[str, dict[str, Any]]) -> str:
    lines = [f"\n== {module}", f"{'case':44} {'figure':22} {'before':>10} {'after':>10} {'after/before':>12}"]
    for case, cols in before.items():
        for col, b in cols.items():
            a = after.get(case, {}).get(col)
            if a is None:
                continue
            ratio = f"{a / b:.2f}" if b else "-"
            lines.append(f"{case[:44]:44} {col[:22]:22} {fmt(b):>10} {fmt(a):>10} {ratio:>12}")
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--before", required=True, type=Path, help="checkout of the earlier revision")
    p.add_argument("--after", type=Path, default=HERE.parent, help="default: this checkout")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--quick", action="store_true")
    p.add_argument("--only", help=f"comma-separated modules (default: {','.join(MODULES)})")
    args = p.parse_args()
    modules = args.only.split(",") if args.only else list(MODULES)
    trees = {"before": args.before.resolve(), "after": args.after.resolve()}
    for module in modules:
        runs: dict[str, list[list[dict[str, Any]]]] = {"before": [], "after": []}
        for i in range(args.rounds):
            order = ["before", "after"] if i % 2 == 0 else ["after", "before"]
            for name in order:
                runs[name].append(run_module(trees[name], module, args.quick))
        print(table(module, median_rows(runs["before"]), median_rows(runs["after"])), flush=True)


if __name__ == "__main__":
    main()
