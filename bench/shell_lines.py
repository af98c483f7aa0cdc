"""Lines of the ROS shell, at one or more git revisions side by side.

    scripts/run python bench/shell_lines.py [REV ...]      # default: HEAD

The shell is the set of modules the ROS shell issue counts: every ``*_node``,
``*_main``, host, inbox, lockstep, transport, barrier and peers module, the
whole of ``ephem_core/ros/``, and ``swarm`` and ``discovery`` (launch files
and generated code are not Python modules of ``src/<pkg>/<pkg>/``). Lines
are physical lines, blank and comment lines included, as ``wc -l`` counts.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHELL = re.compile(r"^src/ephem_\w+/ephem_\w+/(?:ros/[^/]+|(?:\w+_node|\w+_main|host\w*|inbox|lockstep\w*|transport\w*"
                   r"|barrier|peers\w*|swarm|discovery))\.py$")


def shell_files(rev: str) -> dict[str, int]:
    """Path -> line count of every shell module at ``rev``."""
    names = subprocess.run(["git", "ls-tree", "-r", "--name-only", rev, "src"], cwd=ROOT, check=True,
                           capture_output=True, text=True).stdout.split()
    out = {}
    for name in names:
        if SHELL.match(name):
            text = subprocess.run(["git", "show", f"{rev}:{name}"], cwd=ROOT, check=True, capture_output=True,
                                  text=True).stdout
            out[name] = text.count("\n")
    return out


def main(revs: list[str]) -> int:
    counts = {rev: shell_files(rev) for rev in revs}
    paths = sorted(set().union(*counts.values()))
    width = max(len(p) for p in paths)
    print(f"{'module':<{width}}  " + "  ".join(f"{rev[:12]:>12}" for rev in revs))
    for path in paths:
        print(f"{path:<{width}}  " + "  ".join(f"{counts[rev].get(path, 0):>12}" for rev in revs))
    print(f"{'total':<{width}}  " + "  ".join(f"{sum(counts[rev].values()):>12}" for rev in revs))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:] or ["HEAD"]))
