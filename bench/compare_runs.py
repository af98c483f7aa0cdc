"""Two sweeps of one experiment, bag for bag: are the trials the same? (e.g. `--backend ros` against inproc)

    scripts/run python bench/compare_runs.py RUN_A RUN_B [--jobs 2]

For every trial bag found in both run folders (``<condition>/<condition>_trialNN``)
it reads both bags (``ephem_analysis.bags.read_bag``) and compares every
metric row, every column, exactly; it also compares each bag's verdict. It
prints one line per condition (trials, rows, how many equal) and every
trial that differs, is not clean, or is in one folder only, and then the
analysis CSVs the two folders have in common (``analysis/**/*.csv``), byte
for byte.

Exit status: 0 when every trial is in both folders, equal (same seed, same rows) and clean,
and the common analysis CSVs are byte-identical; 1 otherwise.
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path


def trial_bags(run: Path) -> dict[str, Path]:
    """Trial name -> bag folder (one with metadata.yaml, or an unfinished one: read_bag names it)."""
    return {bag.name: bag for bag in sorted(run.glob("*/*_trial[0-9][0-9]"))
            if bag.is_dir() and bag.parent.name == bag.name.rsplit("_trial", 1)[0]}  # not logs/


def compare(pair: tuple[Path, Path]) -> tuple[str, int, str]:
    """(trial, rows, '' when equal and clean, else what is not)."""
    from ephem_analysis.bags import read_bag
    from ephem_core.errors import EphemError

    a_path, b_path = pair
    try:
        a, b = read_bag(a_path), read_bag(b_path)
    except EphemError as error:
        return a_path.name, 0, f"unreadable: {error}"
    problems = []
    for label, result in (("A", a), ("B", b)):
        if not result.clean:
            problems.append(f"{label} not clean: {'; '.join(result.verdict.reasons) or 'incomplete'}")
    if a.spec.get("seed") != b.spec.get("seed"):  # a bag of another trial in its place: rows may agree by chance
        problems.append(f"seeds differ ({a.spec.get('seed')} against {b.spec.get('seed')})")
    if a.rows != b.rows:
        first = next((i for i, (x, y) in enumerate(zip(a.rows, b.rows, strict=False)) if x != y),
                     min(len(a.rows), len(b.rows)))
        problems.append(f"rows differ from row {first} ({len(a.rows)} against {len(b.rows)} rows)")
    return a_path.name, len(a.rows), "; ".join(problems)


def analysis_files(run: Path) -> dict[str, Path]:
    """Every CSV the sweep's analysis wrote (``RUN/analysis/**``)."""
    return {path.relative_to(run).as_posix(): path for path in sorted((run / "analysis").rglob("*.csv"))}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run_a", type=Path)
    parser.add_argument("run_b", type=Path)
    parser.add_argument("--jobs", type=int, default=2, help="bags read in parallel (default 2)")
    args = parser.parse_args()
    a_bags, b_bags = trial_bags(args.run_a), trial_bags(args.run_b)
    common = sorted(set(a_bags) & set(b_bags))
    only = sorted(set(a_bags) ^ set(b_bags))
    with ProcessPoolExecutor(max(1, args.jobs)) as pool:
        results = list(pool.map(compare, [(a_bags[name], b_bags[name]) for name in common]))
    by_condition: dict[str, list[tuple[str, int, str]]] = {}
    for result in results:
        by_condition.setdefault(result[0].rsplit("_trial", 1)[0], []).append(result)
    print(f"A = {args.run_a}\nB = {args.run_b}")
    print(f"{'condition':<12}{'trials':>8}{'rows':>8}{'equal':>8}")
    for condition, rows in sorted(by_condition.items()):
        equal = sum(1 for _, _, problem in rows if not problem)
        print(f"{condition:<12}{len(rows):>8}{sum(r for _, r, _ in rows):>8}{equal:>8}")
    print(f"{'all':<12}{len(results):>8}{sum(r for _, r, _ in results):>8}"
          f"{sum(1 for *_, p in results if not p):>8}")
    for name, _, problem in results:
        if problem:
            print(f"{name}: {problem}")
    for name in only:
        print(f"{name}: only in {'A' if name in a_bags else 'B'}")
    a_files, b_files = analysis_files(args.run_a), analysis_files(args.run_b)
    shared = sorted(set(a_files) & set(b_files))
    differ = [name for name in shared if a_files[name].read_bytes() != b_files[name].read_bytes()]
    if shared:
        print(f"analysis CSVs: {len(shared)} in both, {len(shared) - len(differ)} byte-identical"
              + (f"; differ: {', '.join(differ)}" if differ else ""))
    ok = bool(results) and not only and not differ and all(not problem for *_, problem in results)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
