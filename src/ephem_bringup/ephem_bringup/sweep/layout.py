"""Where a sweep keeps its trials in RUN_DIR, how it tells a finished trial, and its lock and manifest.

``RUN_DIR/<condition>/<condition>_trialNN/`` holds one finished bag per
trial. A trial is written under ``RUN_DIR/<condition>/.partial/`` and renamed
into place only once its bag is closed (:func:`publish`), so a bag in place is
always complete, whoever wrote it: a pool worker, a Dask worker on a shared
folder, or the client writing bytes a Dask worker streamed back.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from collections.abc import Sequence
from pathlib import Path
from typing import IO, Any

import yaml

from ephem_core.config import TrialSpec
from ephem_core.errors import EphemError

PARTIAL_DIR = ".partial"
ANALYSIS_DIR = "analysis"
LOCK_FILE = ".sweep.lock"
MANIFEST_FILE = "sweep.yaml"
SHARE_FILE = ".sweep-share"  # a token from the client: a Dask worker that reads it back shares RUN_DIR


class SweepError(EphemError):
    """The sweep cannot start or continue; the message says why."""


def bag_path(run_dir: Path, spec: TrialSpec) -> Path:
    return run_dir / spec.condition / spec.name


def partial_path(run_dir: Path, spec: TrialSpec, attempt: str = "") -> Path:
    """Where a trial is written before it is renamed into place; ``attempt`` makes the place unique.

    The bag folder keeps the trial's name (the bag's files are named after it).
    """
    partial = run_dir / spec.condition / PARTIAL_DIR
    return (partial / attempt / spec.name) if attempt else partial / spec.name


def is_complete_bag(path: Path) -> bool:
    return (path / "metadata.yaml").is_file()


def publish(partial: Path, final: Path) -> bool:
    """Rename a closed bag into place; False (and ``partial`` removed) if another attempt got there first.

    Two attempts of one trial can both finish when a worker thought lost was
    only slow; they ran the same seed, so the first one in place is kept.
    """
    if not is_complete_bag(partial):
        raise SweepError(f"{partial}: the trial ended without a finished bag")
    final.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.rename(partial, final)
    except OSError:
        if is_complete_bag(final):
            shutil.rmtree(partial, ignore_errors=True)
            return False
        raise
    return True


def _normalised(data: Any) -> Any:
    return json.loads(json.dumps(data, sort_keys=True, default=list))


def _differences(stored: dict[str, Any], wanted: dict[str, Any], prefix: str = "") -> list[str]:
    out = []
    for key in sorted(set(stored) | set(wanted)):
        a, b = stored.get(key), wanted.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            out += _differences(a, b, f"{prefix}{key}.")
        elif a != b:
            out.append(f"{prefix}{key}: {a!r} in the bag, {b!r} now")
    return out


def spec_differences(stored: dict[str, Any], wanted: dict[str, Any]) -> list[str]:
    """The fields in which two trial specs (as in the bag metadata) differ, one line each."""
    return _differences(_normalised(stored), _normalised(wanted))


def is_finished(run_dir: Path, spec: TrialSpec) -> bool:
    """True if the trial's bag is in place and was made with these settings (else SweepError)."""
    from ephem_analysis.bags import read_info
    from ephem_analysis.bags import BagError

    path = bag_path(run_dir, spec)
    if not path.exists():
        return False
    if not is_complete_bag(path):
        raise SweepError(f"{path} exists but is not a finished bag; move or delete it to rerun that trial")
    try:
        stored = read_info(path)["spec"]
    except BagError as error:
        raise SweepError(f"{error}; move or delete it to rerun that trial") from None
    differences = spec_differences(stored, spec.to_dict())
    if differences:
        raise SweepError(
            f"{path} was made with other settings ({'; '.join(differences[:3])}"
            f"{'; ...' if len(differences) > 3 else ''}): use another --out, or delete it"
        )
    return True


def tidy_partials(run_dir: Path, specs: Sequence[TrialSpec]) -> None:
    """Drop what unfinished attempts left under ``.partial`` (called once no trial of ours runs)."""
    for condition in sorted({s.condition for s in specs}):
        shutil.rmtree(run_dir / condition / PARTIAL_DIR, ignore_errors=True)


def lock_run_dir(run_dir: Path) -> IO[str]:
    """Hold RUN_DIR for this sweep (until the returned file is closed), or SweepError."""
    import fcntl

    handle = (run_dir / LOCK_FILE).open("w")
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        handle.close()
        raise SweepError(f"{run_dir}: another sweep is running on this folder") from None
    handle.write(str(os.getpid()))
    handle.flush()
    return handle


def check_manifest(run_dir: Path, experiment_path: Path) -> None:
    """SweepError if RUN_DIR holds the sweep of another experiment file (its ``sweep.yaml`` says which)."""
    manifest = run_dir / MANIFEST_FILE
    if not manifest.is_file():
        return
    try:
        stored = yaml.safe_load(manifest.read_text(encoding="utf-8")) or {}
    except (OSError, yaml.YAMLError) as error:
        raise SweepError(f"{manifest}: unreadable ({error}); move it away or use another --out") from None
    before = stored.get("experiment") if isinstance(stored, dict) else None
    now = str(experiment_path.resolve())
    if before is not None and before != now:
        raise SweepError(f"{run_dir} holds a sweep of {before} ({manifest}), not of {now}: use another --out")


def write_manifest(run_dir: Path, experiment_path: Path, specs: Sequence[TrialSpec], backend: str,
                   storage: str, command: str | None, runner: str, run: dict[str, Any] | None = None) -> None:
    """``RUN_DIR/sweep.yaml``: how the run was made (its last invocation).

    ``run`` adds what names and shapes the run: its ``label``, the ``--set``
    ``overrides``, the ``grid`` and the crossed experiment file (``grid_file``),
    which the analysis reports.
    """
    conditions: dict[str, dict[str, int]] = {}
    for s in specs:
        entry = conditions.setdefault(s.condition, {"trials": 0, "iterations": s.iterations})
        entry["trials"] += 1
    manifest = {
        "experiment": str(experiment_path.resolve()),
        "command": command,
        "backend": backend,
        "storage": storage,
        "runner": runner,
        **(run or {}),
        "conditions": conditions,
        "updated": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    (run_dir / MANIFEST_FILE).write_text(yaml.safe_dump(manifest, sort_keys=False), encoding="utf-8")
