"""The KT-BT reference simulator's CSV logs (``../shared/reference/ktbt-simdata``).

Format (see ``SOURCE.md`` there): one header line, a trailing comma on every
line, blank lines between some rows, a row every 100 or 10 iterations, and
24 columns (2021 files) or 35 (2022 files: 11 ``Known St. <colours>``
columns, each name with a leading blank). One exact duplicate row occurs;
rows whose iteration repeats are dropped (the first is kept).

Used by the analysis (to write our results in the same columns) and by the
calibration (to compare with the reference figures)::

    for trial in load_reference("…/EL_25_25_0_0_0_0_N_25_25_25_25_200_20000"):
        trial.iteration, trial.delivered, trial.knowledge_pct   # numpy arrays
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ephem_core.errors import ReferenceDataError

# The 2022 header, verbatim (the 2021 one is its first 24 names).
REFERENCE_COLUMNS: tuple[str, ...] = (
    "Iteration",
    "T-Red Collected",
    "T- Green Collected",
    "T- Yellow Collected",
    "T- Blue Collected",
    "Cur. Lrn Req.",
    "Cur. Teach Resp.",
    "Cur. RandomWalk States",
    "Cur. Target Carry States",
    "Cum. Lrn. Req.",
    "Cum. Teach. Resp.",
    "Direct Learn Cum",
    "Buf Learn Cum.",
    "Cum. Pass Learn",
    "Cum Targets Carried",
    "Cur. Known St. Red",
    "Cur. Known St. Green",
    "Cur. Known St. Yellow",
    "Cur. Known St. Blue",
    "Cur. 0 Cond. Known",
    "Cur. 1 Cond. Known",
    "Cur. 2 Cond. Known",
    "Cur. 3 Cond. Known",
    "Cur. 4 Cond. Known",
    " Known St. RG",
    " Known St. RY",
    " Known St. RB",
    " Known St. GY",
    " Known St. GB",
    " Known St. YB",
    " Known St. RGY",
    " Known St. RGB",
    " Known St. RYB",
    " Known St. GYB",
    " Known St. RGYB",
)
REFERENCE_COLUMNS_2021 = REFERENCE_COLUMNS[:24]

COLLECTED = REFERENCE_COLUMNS[1:5]
KNOWN = REFERENCE_COLUMNS[15:19]
COND_KNOWN = REFERENCE_COLUMNS[19:24]


@dataclass
class ReferenceTrial:
    path: Path
    trial: int  # the N of ``…_Tr_N.csv``
    columns: tuple[str, ...]  # header names, stripped
    data: dict[str, np.ndarray]  # stripped column name -> values (float)

    @property
    def iteration(self) -> np.ndarray:
        return self.data["Iteration"]

    @property
    def delivered(self) -> np.ndarray:
        """Targets delivered so far, all colours."""
        return sum(self.data[name.strip()] for name in COLLECTED)

    @property
    def n_robots(self) -> int:
        """Robots in the trial: the sum of the ``Cur. k Cond. Known`` columns (same on every row)."""
        return int(sum(self.data[name][0] for name in COND_KNOWN))

    @property
    def knowledge_pct(self) -> np.ndarray:
        """(R_k + G_k + Y_k + B_k) / (4 N) * 100 from the ``Cur. Known St.`` columns."""
        known = sum(self.data[name] for name in KNOWN)
        return 100.0 * known / (4 * self.n_robots)

    def column(self, name: str) -> np.ndarray:
        return self.data[name.strip()]


def parse_reference_csv(path: str | Path) -> ReferenceTrial:
    """Parse one ``…_Tr_N.csv`` log."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8-sig").splitlines()
    except OSError as error:
        raise ReferenceDataError(f"{path}: cannot read ({error.strerror or error})") from None
    header_line = next((i for i, line in enumerate(lines) if line.strip()), None)
    if header_line is None:
        raise ReferenceDataError(f"{path}: empty file")
    columns = _cells(lines[header_line])
    if not columns or columns[0] != "Iteration":
        raise ReferenceDataError(f"{path}:{header_line + 1}: header must start with 'Iteration', got {columns[:1]}")
    expected = tuple(name.strip() for name in REFERENCE_COLUMNS[: len(columns)])
    if tuple(columns) != expected:
        raise ReferenceDataError(f"{path}:{header_line + 1}: unexpected header (not the KT-BT log columns)")
    width = len(columns)
    cells_of_rows: list[list[str]] = []
    numbers: list[int] = []
    for number, line in enumerate(lines[header_line + 1:], start=header_line + 2):
        if not line.strip():
            continue
        cells = line.rstrip().split(",")
        if len(cells) == width + 1 and not cells[-1].strip():
            cells.pop()  # the trailing comma
        if len(cells) != width:
            raise ReferenceDataError(f"{path}:{number}: {len(cells)} values, expected {width}")
        cells_of_rows.append([cell if cell.strip() else "nan" for cell in cells])  # empty: not measured
        numbers.append(number)
    try:
        table = np.array(cells_of_rows, dtype=float).reshape(len(cells_of_rows), width)
    except ValueError:
        for cells, number in zip(cells_of_rows, numbers):  # find the culprit for the message
            try:
                [float(cell) for cell in cells]
            except ValueError:
                raise ReferenceDataError(f"{path}:{number}: not a number in {','.join(cells)!r}") from None
        raise
    # a repeated iteration (one exact duplicate row exists in the data): keep the first
    _, first = np.unique(table[:, 0], return_index=True)
    table = table[np.sort(first)]
    data = {name: table[:, j] for j, name in enumerate(columns)}
    match = re.search(r"_Tr_(\d+)\.csv$", path.name)
    return ReferenceTrial(path, int(match.group(1)) if match else 0, tuple(columns), data)


def _cells(line: str) -> list[str]:
    """Header cells, without the trailing comma's empty cell."""
    cells = [cell.strip() for cell in line.rstrip().split(",")]
    if cells and cells[-1] == "":
        cells.pop()  # the trailing comma
    return cells


def load_reference(folder: str | Path) -> list[ReferenceTrial]:
    """Every trial log (``*_Tr_N.csv`` with rows) of one reference data set, by trial number."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ReferenceDataError(f"{folder}: no such reference folder")
    trials = [parse_reference_csv(path) for path in folder.glob("*_Tr_*.csv")]
    trials = [t for t in trials if len(t.iteration)]
    if not trials:
        raise ReferenceDataError(f"{folder}: no trial logs (*_Tr_N.csv) with rows")
    return sorted(trials, key=lambda t: t.trial)
