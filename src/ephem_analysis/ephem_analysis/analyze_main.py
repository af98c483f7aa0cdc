"""``analyze``: the command line of the analysis, of bag recovery and of the movie.

Usage::

    analyze RUN_DIR [--out OUT_DIR] [--jobs N]     # default OUT_DIR: RUN_DIR/analysis
    analyze RUN1 RUN2 ... --out OUT_DIR            # several runs in one set of tables
    analyze --recover BAG [BAG ...]                # make bags of killed writers readable
    analyze --movie OUT.gif BAG                    # the trial as an animated GIF (MP4 with ffmpeg)

What ``analyze RUN_DIR`` writes: :mod:`ephem_analysis.analyze`.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from ephem_core.cli import EXIT_NOT_CLEAN, run_main
from ephem_core.errors import BagError

from ephem_analysis.analyze import Analysis, analyze_run
from ephem_analysis.bags import recover_bag
from ephem_analysis.discover import find_bags


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="analyze",
        description="Analyse a run folder of ephem bags: tidy tables (steps and trials, .parquet and .csv: "
        "pd.read_parquet('RUN_DIR/analysis/steps.parquet')), per-trial and per-condition CSV (also in the KT-BT "
        "reference logs' columns), plots of targets collected and Knowledge% with 95% bands (min-max below 3 "
        "trials), and report.md with a summary and a verdict per finding of the study the run can test. Or, "
        "with --recover, make bags of killed writers readable; with --movie, render a bag.",
        epilog="Exit status: 0 all bags analysed, 1 some bags failed (named on stderr; the rest analysed), "
        "2 nothing to analyse or bad arguments, 3 no clean trial left for the statistics (every trial "
        "incomplete or perturbed; each is named with why).",
    )
    parser.add_argument("run_dirs", nargs="*", type=Path, metavar="RUN_DIR",
                        help="folder holding the bags (searched recursively); several run folders make one set of "
                        "tables keyed by condition, trial, seed, label (sweep --label, else the folder's name) and "
                        "every parameter that differs anywhere in them, and need --out")
    parser.add_argument("--out", type=Path, default=None, metavar="OUT_DIR",
                        help="output folder (default: RUN_DIR/analysis with one run folder)")
    parser.add_argument("--jobs", type=int, default=1, metavar="N", help="bags read in parallel (default 1)")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr (default: progress shown)")
    parser.add_argument("--include-perturbed", action="store_true",
                        help="keep complete but perturbed trials (robots missing, barrier timeouts, foreign "
                        "messages) in the statistics; the report says so (default: left out)")
    parser.add_argument("--recover", nargs="+", type=Path, metavar="BAG",
                        help="rebuild each BAG left unfinished by a killed writer (keeps the original storage "
                        "file as <file>.killed) and exit")
    parser.add_argument("--movie", type=Path, metavar="OUT.gif",
                        help="instead of the analysis, render the bag RUN_DIR (or the one bag below it) to an "
                        "animated GIF, or an MP4 when ffmpeg is installed: the arena with the curves beside it")
    parser.add_argument("--movie-fps", type=float, default=10.0, metavar="FPS",
                        help="frames per second of the movie (default 10)")
    parser.add_argument("--movie-frames", type=int, default=None, metavar="N",
                        help="at most this many frames, evenly spread (default: every /world/state)")
    return parser


def movie_main(args: argparse.Namespace, source: Path) -> int:
    """``analyze --movie OUT BAG``: see :mod:`ephem_analysis.movie`."""
    from ephem_analysis.movie import MovieError, render_movie, stderr_progress

    bags = find_bags(source) if source.is_dir() else []
    if len(bags) != 1:
        found = f"{len(bags)} bags" if bags else "no bag"
        print(f"analyze: --movie needs one bag, and {source} holds {found}; give the bag's folder", file=sys.stderr)
        return 2
    try:
        result = render_movie(bags[0], args.movie, fps=args.movie_fps, max_frames=args.movie_frames,
                              progress=None if args.quiet else stderr_progress("movie"))
    except (MovieError, BagError) as error:
        print(f"analyze: {error}", file=sys.stderr)
        return 2
    print(f"{result.path}: {result.frames} frames, {result.seconds:.1f} s, {result.bytes / 1e6:.2f} MB")
    return 0


def recover_main(bags: Sequence[Path]) -> int:
    """``analyze --recover BAG ...``: rebuild each bag; 1 when one of them cannot be recovered."""
    status = 0
    for bag in bags:
        try:
            result = recover_bag(bag)
        except BagError as error:
            print(f"analyze: {error}", file=sys.stderr)
            status = 1
            continue
        if result.recovered:
            print(f"{bag}: recovered {result.message_count} messages through step {result.last_step} "
                  f"(original kept as {result.backup.name if result.backup else '-'})")
        else:
            print(f"{bag}: already complete, left as it is")
    return status


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.recover:
        return recover_main(args.recover)
    if not args.run_dirs:
        parser.error("RUN_DIR is required (or --recover BAG)")
    if args.movie is not None:
        if len(args.run_dirs) > 1:
            parser.error("--movie renders one bag: give one RUN_DIR")
        return movie_main(args, args.run_dirs[0])
    if len(args.run_dirs) > 1 and args.out is None:
        parser.error(f"{len(args.run_dirs)} run folders: give --out OUT_DIR for their common analysis")
    if args.jobs < 1:
        parser.error("--jobs must be >= 1")
    try:
        runs = args.run_dirs if len(args.run_dirs) > 1 else args.run_dirs[0]
        analysis = analyze_run(runs, args.out, jobs=args.jobs, quiet=args.quiet,
                               include_perturbed=args.include_perturbed)
    except BagError as error:
        print(f"analyze: {error}", file=sys.stderr)
        return 2
    return report_analysis(analysis, args.quiet)


def report_analysis(analysis: Analysis, quiet: bool) -> int:
    """Say on stderr what the analysis read, failed and found; its exit status (the parser's epilog)."""
    for failure in analysis.failures:
        print(f"analyze: FAILED {failure.message}", file=sys.stderr)
    for note in analysis.notes:
        print(f"analyze: note: {note}", file=sys.stderr)
    if not quiet:
        others = ", ".join(str(r) for r in analysis.reports[1:])
        print(f"[analyze] {len(analysis.results)} bag(s) analysed, {len(analysis.failures)} failed; "
              f"report: {analysis.report}" + (f" (and {others})" if others else ""), file=sys.stderr)
        for finding in analysis.findings:
            if finding.verdict != "not tested":
                print(f"[analyze] finding {finding.number}: {finding.verdict}", file=sys.stderr)
    if analysis.results and not analysis.conditions:
        print(f"analyze: no clean trial left for the statistics ({len(analysis.results)} read, every one "
              "incomplete or perturbed: see the notes above)", file=sys.stderr)
        return EXIT_NOT_CLEAN
    return 1 if analysis.failures else 0


def entry_point() -> None:
    run_main(main, prog="analyze")


if __name__ == "__main__":
    entry_point()
