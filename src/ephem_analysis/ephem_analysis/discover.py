"""Finding the bags of a run folder and reading them, in parallel if asked; one bad bag never stops the rest."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

from ephem_core.errors import BagError

from ephem_analysis.bags import PARTIAL_FILE, TrialResult, read_bag
from ephem_analysis.study import condition_sort_key

__all__ = ["Failure", "find_bags", "read_bags"]


@dataclass
class Failure:
    path: Path
    message: str


def _looks_like_bag(files: list[str]) -> bool:
    return "metadata.yaml" in files or PARTIAL_FILE in files or any(f.endswith((".mcap", ".db3")) for f in files)


def find_bags(run_dir: Path, exclude: Iterable[Path] = ()) -> list[Path]:
    """Every bag folder below ``run_dir`` (sorted), skipping dot-folders and ``exclude``.

    Symlinked folders are followed (a run folder may gather bags of other
    runs by linking them); a folder reached twice, through a link or a link
    cycle, is taken once, under the first path found.
    """
    excluded = {p.resolve() for p in exclude}
    bags: list[Path] = []
    seen: set[Path] = set()
    for root, dirs, files in os.walk(run_dir, followlinks=True):
        here = Path(root)
        real = here.resolve()
        if real in seen:
            dirs[:] = []
            continue
        seen.add(real)
        if _looks_like_bag(files):
            bags.append(here)
            dirs[:] = []
            continue
        dirs[:] = sorted(d for d in dirs if not d.startswith(".") and (here / d).resolve() not in excluded)
    return sorted(bags)


def _read(path: str) -> TrialResult | Failure:
    try:
        return read_bag(path)
    except BagError as error:
        return Failure(Path(path), str(error))
    except Exception as error:  # noqa: BLE001  never lose the whole analysis to one bag
        return Failure(Path(path), f"{path}: unexpected error while reading: {type(error).__name__}: {error}")


def read_bags(
    paths: Sequence[Path], jobs: int = 1, progress: Callable[[int, int], None] | None = None
) -> tuple[list[TrialResult], list[Failure]]:
    """Read every bag (``jobs`` worker processes); (results in study order, failures by path)."""
    results: list[TrialResult] = []
    failures: list[Failure] = []

    def take(outcome: TrialResult | Failure) -> None:
        if isinstance(outcome, Failure):
            failures.append(outcome)
        else:
            results.append(outcome)

    if jobs > 1 and len(paths) > 1:
        import multiprocessing

        with ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
            futures = [pool.submit(_read, str(p)) for p in paths]
            for done, future in enumerate(as_completed(futures), start=1):
                take(future.result())
                if progress:
                    progress(done, len(paths))
    else:
        for done, path in enumerate(paths, start=1):
            take(_read(str(path)))
            if progress:
                progress(done, len(paths))
    results.sort(key=lambda r: (condition_sort_key(r.condition), r.trial, str(r.path)))
    failures.sort(key=lambda f: str(f.path))
    return results, failures
