"""The ``sweep`` command line: arguments, exit status, and the analysis at the end."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from ephem_core.cli import EXIT_NOT_CLEAN, add_set_argument, find_config
from ephem_core.errors import ConfigError, EphemError

from ephem_bringup.sweep.grid import parse_seeds
from ephem_bringup.sweep.jobs import DOMAIN_BASE, MAX_DOMAIN, Backend, Storage
from ephem_bringup.sweep.layout import ANALYSIS_DIR, SweepError
from ephem_bringup.sweep.run import run_sweep


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sweep",
        description="Run an experiment's conditions x trials, one rosbag2 bag per trial in "
        "RUN_DIR/<condition>/<condition>_trialNN, resuming where a previous run stopped, then analyse RUN_DIR.",
        epilog="Exit status: 0 done, 1 some trials or bags failed, 2 bad arguments or config, 3 some trials "
        "ran but are not clean (incomplete or perturbed: named with why, left out of the statistics), "
        "130 interrupted (rerun the same command to resume). Trials on a Dask cluster: docs/cluster.md.",
    )
    parser.add_argument("experiment", type=lambda text: Path(find_config(text)),
                        help="experiment YAML file, e.g. config/study.yaml, or the NAME of an installed one (study, "
                        "modes, demo: share/ephem_bringup/config)")
    parser.add_argument("--out", type=Path, required=True, metavar="RUN_DIR",
                        help="run folder, created if missing (required)")
    parser.add_argument("--conditions", metavar="A,B", help="comma-separated conditions (default: all)")
    parser.add_argument("--trials", type=int, metavar="N", help="trials per condition (default: the config's)")
    parser.add_argument("--seeds", metavar="S", help="the trials' seeds, a list or a range: 1,2,5 or 1-10 or 1-3,7; "
                        "seed = trial.base_seed + trial, so seed s is trial s - base_seed (default: --trials' "
                        "seeds, base_seed on)")
    parser.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2",
                        help="cross every condition with these values of a parameter (a --set key), e.g. "
                        "--grid brain.comm_range=1.0,2.0; repeatable (every combination); conditions are named "
                        "from their values (T1K_comm_range-1p0) and written to RUN_DIR/grid/<experiment>.yaml "
                        "(default: no grid)")
    parser.add_argument("--label", metavar="NAME",
                        help="the run's name in a multi-run analysis (analyze RUN1 RUN2 ...), kept in "
                        "RUN_DIR/sweep.yaml (default: the run folder's name)")
    parser.add_argument("--iterations", type=int, metavar="N", help="iterations per trial (default: the config's)")
    parser.add_argument("--jobs", type=int, default=1, metavar="N",
                        help="trials run in parallel on this machine, and bags read in parallel by the analysis "
                        "(default: 1)")
    parser.add_argument("--backend", choices=[b.value for b in Backend], default=Backend.INPROC.value,
                        help="inproc: world and robots stepped in one process; ros: ROS 2 nodes over DDS "
                        "(default: inproc)")
    parser.add_argument("--storage", choices=[s.value for s in Storage], default=Storage.MCAP.value,
                        help="bag storage (default: mcap)")
    parser.add_argument("--domain-base", type=int, default=DOMAIN_BASE, metavar="N",
                        help="with --backend ros: each trial takes the first ROS_DOMAIN_ID from N up to "
                        f"{MAX_DOMAIN} that its host has free (a lock file per domain, which the tests and Dask "
                        f"workers take too), so parallel trials never share one (default: {DOMAIN_BASE})")
    parser.add_argument("--dask", metavar="ADDRESS",
                        help="run the trials on the Dask scheduler at ADDRESS (e.g. tcp://10.0.0.1:8786), or on "
                        "a cluster of N workers started here with local:N; --jobs then sets only the analysis's "
                        "jobs; see docs/cluster.md (default: no Dask, trials run here)")
    parser.add_argument("--no-analysis", action="store_true",
                        help="do not analyse RUN_DIR at the end (default: analyse)")
    add_set_argument(parser)
    return parser


def _check(parser: argparse.ArgumentParser, args: argparse.Namespace) -> list[str] | None:
    """The conditions asked for; exits 2 (parser.error) on a bad combination of arguments."""
    if args.jobs < 1:
        parser.error("--jobs must be >= 1")
    if not 0 <= args.domain_base <= MAX_DOMAIN:
        parser.error(f"--domain-base: must be in 0..{MAX_DOMAIN}, got {args.domain_base}")
    if args.backend == Backend.ROS.value and args.dask is None and args.domain_base + args.jobs - 1 > MAX_DOMAIN:
        parser.error(f"--jobs: at most {MAX_DOMAIN - args.domain_base + 1} with --backend ros and --domain-base "
                     f"{args.domain_base} (one ROS_DOMAIN_ID each, up to {MAX_DOMAIN})")
    if args.trials is not None and args.trials < 1:
        parser.error("--trials must be >= 1")
    if args.iterations is not None and args.iterations < 1:
        parser.error("--iterations must be >= 1")
    if args.label is not None and not args.label.strip():
        parser.error("--label: give a name")
    if not args.conditions:
        return None
    conditions = [c.strip() for c in args.conditions.split(",") if c.strip()]
    if not conditions:
        parser.error("--conditions: give at least one condition name")
    return conditions


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    conditions = _check(parser, args)
    try:
        command = " ".join(["sweep", *(sys.argv[1:] if argv is None else argv)])
        seeds = parse_seeds(args.seeds) if args.seeds is not None else None
        outcomes = run_sweep(args.experiment, args.out, conditions, args.trials, args.iterations, args.jobs,
                             args.backend, args.storage, command=command, domain_base=args.domain_base,
                             dask=args.dask, overrides=args.overrides, grid=args.grid, seeds=seeds,
                             label=args.label)
    except KeyboardInterrupt:
        print("\n[sweep] interrupted; finished trials are kept, rerun the same command to resume",
              file=sys.stderr)
        return 130
    except (ConfigError, SweepError) as error:
        print(f"sweep: {error}", file=sys.stderr)
        return 2
    except EphemError as error:
        print(f"sweep: {error}", file=sys.stderr)
        return 1
    failed = [o for o in outcomes if not o.ok]
    status = 1 if failed else 0
    if failed:
        print(f"[sweep] {len(failed)} trial(s) failed: {', '.join(o.name for o in failed)}; "
              "rerun the same command to retry them", file=sys.stderr)
    if not args.no_analysis:
        analysis_status = analyse(args.out, args.jobs)
        status = max(status, analysis_status)
    return status


def analyse(run_dir: Path, jobs: int) -> int:
    """Analyse RUN_DIR into RUN_DIR/analysis; 1 if a bag could not be analysed, else 0."""
    from ephem_analysis.analyze import analyze_run
    from ephem_analysis.bags import BagError

    try:
        analysis = analyze_run(run_dir, run_dir / ANALYSIS_DIR, jobs=jobs)
    except BagError as error:
        print(f"sweep: analysis: {error}", file=sys.stderr)
        return 1
    for failure in analysis.failures:
        print(f"sweep: analysis: FAILED {failure.message}", file=sys.stderr)
    others = ", ".join(str(r) for r in analysis.reports[1:])
    print(f"[sweep] report: {analysis.report}" + (f" (and {others})" if others else ""), file=sys.stderr)
    if analysis.failures:
        return 1
    # A trial that ran but is not clean (incomplete, perturbed) is left out of
    # the statistics and makes the sweep exit EXIT_NOT_CLEAN, with why.
    unclean = [r for r in analysis.results if not r.clean]
    for result in unclean:
        print(f"sweep: {result.name} is {result.verdict.status}: " + "; ".join(result.verdict.reasons),
              file=sys.stderr)
    return EXIT_NOT_CLEAN if unclean else 0


def entry_point() -> None:
    """Console script ``sweep``."""
    from ephem_core.cli import run_main

    run_main(main, prog="sweep")
