"""Write the compact copy of the KT-BT reference logs that ephem ships (``data/reference/ktbt/grid.csv.gz``).

The two shared data sets (``EL_25_25``: 3 trials, ``NL``: 20 trials; MIT
licensed, data/reference/ktbt/README.md) on the 100-iteration grid, read with
``ephem_analysis.reference`` (which corrects the mislabelled two-colour
columns). ``bench/calibrate.py`` and the tests read the grid, so neither needs
the original logs. Rerun only to rebuild it from the logs::

    python bench/reference_grid.py PATH/TO/ktbt-simdata
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for _pkg in ("ephem_core", "ephem_analysis"):
    if str(ROOT / "src" / _pkg) not in sys.path:
        sys.path.insert(0, str(ROOT / "src" / _pkg))

from ephem_analysis.reference import load_reference, write_grid  # noqa: E402

GRID = ROOT / "data" / "reference" / "ktbt" / "grid.csv.gz"
FOLDERS = {
    "EL_25_25": "EL_25_25_0_0_0_0_N_25_25_25_25_200_20000",
    "NL": "NL_0_0_10_10_10_10_N_45_18_19_18_200_-1",
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("logs", type=Path, help="the folder holding the reference data sets (ktbt-simdata)")
    parser.add_argument("--out", type=Path, default=GRID)
    args = parser.parse_args(argv)
    sets = {name: load_reference(args.logs / folder) for name, folder in FOLDERS.items()}
    rows = write_grid(sets, args.out)
    print(f"{args.out}: {rows} rows ({', '.join(f'{k}: {len(v)} trials' for k, v in sets.items())})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
