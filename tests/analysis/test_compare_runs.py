"""bench/compare_runs.py: two run folders compared bag for bag (how a ROS study is checked against inproc)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = str(ROOT / "bench" / "compare_runs.py")


def compare(a: Path, b: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, SCRIPT, str(a), str(b), "--jobs", "1"], capture_output=True, text=True,
                          timeout=300)


@pytest.mark.subprocess
def test_a_run_equals_its_copy_and_a_swapped_or_missing_bag_is_named(study_run, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(study_run, copy)
    same = compare(study_run, copy)
    assert same.returncode == 0, same.stdout + same.stderr
    (total,) = [line.split() for line in same.stdout.splitlines() if line.startswith("all ")]
    assert total[1] == total[3] == "8"  # 4 conditions x 2 trials, all equal

    # T1K trial 0's bag replaced by trial 1's, and NL trial 1's bag gone.
    swapped = copy / "T1K" / "T1K_trial00"
    shutil.rmtree(swapped)
    shutil.copytree(copy / "T1K" / "T1K_trial01", swapped)
    shutil.rmtree(copy / "NL" / "NL_trial01")
    differ = compare(study_run, copy)
    assert differ.returncode == 1
    assert "T1K_trial00: seeds differ" in differ.stdout
    assert "NL_trial01: only in A" in differ.stdout
