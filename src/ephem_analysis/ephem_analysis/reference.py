"""The KT-BT reference simulator's CSV logs (its released ``ktbt-simdata``; the grid ephem ships is ``data/reference/ktbt/``).

Format (see ``SOURCE.md`` there): one header line, a trailing comma on every
line, blank lines between some rows, a row every 100 or 10 iterations, and
24 columns (2021 files) or 35 (2022 files: 11 ``Known St. <colours>``
columns, each name with a leading blank). One exact duplicate row occurs;
rows whose iteration repeats are dropped (the first is kept). The 2022
files' RG, RY and RB columns hold RY, RB and RG (``MISLABELLED``): read
data are under the names of what they count.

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

# The build writes the first three two-colour counts in the order RY, RB, RG under the header's RG, RY, RB
# (KTBT-MECHANISMS.md section 7, "Header/data mismatch"): the column labelled RG holds RY, RY holds RB and
# RB holds RG. Reading puts each value under the name of what it counts.
MISLABELLED = {"Known St. RY": "Known St. RG", "Known St. RB": "Known St. RY", "Known St. RG": "Known St. RB"}

COLLECTED = REFERENCE_COLUMNS[1:5]
KNOWN = REFERENCE_COLUMNS[15:19]
COND_KNOWN = REFERENCE_COLUMNS[19:24]


def _column_sum(columns: list[np.ndarray]) -> np.ndarray:
    """The columns added element by element, in their order (from zero, as ``sum`` does)."""
    return sum(columns, np.zeros_like(columns[0]))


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
        return _column_sum([self.data[name.strip()] for name in COLLECTED])

    @property
    def n_robots(self) -> int:
        """Robots in the trial: the sum of the ``Cur. k Cond. Known`` columns (same on every row)."""
        return int(sum(self.data[name][0] for name in COND_KNOWN))

    @property
    def knowledge_pct(self) -> np.ndarray:
        """(R_k + G_k + Y_k + B_k) / (4 N) * 100 from the ``Cur. Known St.`` columns."""
        known = _column_sum([self.data[name] for name in KNOWN])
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
        for cells, number in zip(cells_of_rows, numbers, strict=True):  # find the culprit for the message
            try:
                [float(cell) for cell in cells]
            except ValueError:
                raise ReferenceDataError(f"{path}:{number}: not a number in {','.join(cells)!r}") from None
        raise
    # a repeated iteration (one exact duplicate row exists in the data): keep the first
    _, first = np.unique(table[:, 0], return_index=True)
    table = table[np.sort(first)]
    data = {name: table[:, j] for j, name in enumerate(columns)}
    # what each mislabelled column counts <- the column it is written under
    data.update({truth: data[label] for truth, label in MISLABELLED.items() if label in data})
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


# ---------------------------------------------------------------------------
# the compact grid shipped with ephem (data/reference/ktbt, bench/reference_grid.py)

GRID_STEP = 100  # iterations between the grid's rows (the 2021 logs' own row interval)


def write_grid(sets: dict[str, list[ReferenceTrial]], path: str | Path) -> int:
    """Write the reference trials on the 100-iteration grid as one CSV (gzip if ``path`` ends in .gz); rows written.

    Columns: ``set``, ``trial`` and every log column (corrected names), a
    row per trial and grid iteration the log has. Columns a log lacks (the
    2021 files have no two-colour counts) are empty.
    """
    import pandas as pd  # type: ignore[import-untyped]  # untyped; pandas-stubs not pinned

    names = [name.strip() for name in REFERENCE_COLUMNS]
    frames = []
    for set_name, trials in sets.items():
        for trial in trials:
            keep = (trial.iteration % GRID_STEP) == 0
            frame = pd.DataFrame({name: trial.data[name][keep] if name in trial.data else np.nan for name in names})
            frame.insert(0, "trial", trial.trial)
            frame.insert(0, "set", set_name)
            frames.append(frame)
    table = pd.concat(frames, ignore_index=True)
    table.to_csv(path, index=False, float_format="%.10g")
    return len(table)


def load_grid(path: str | Path) -> dict[str, list[ReferenceTrial]]:
    """The shipped grid: per data set, its trials (``ReferenceTrial``, columns as read from the logs)."""
    import pandas as pd

    path = Path(path)
    try:
        table = pd.read_csv(path)
    except (OSError, ValueError) as error:
        raise ReferenceDataError(f"{path}: cannot read the reference grid ({error})") from None
    missing = {"set", "trial", "Iteration"} - set(table.columns)
    if missing:
        raise ReferenceDataError(f"{path}: not a reference grid (missing {', '.join(sorted(missing))})")
    out: dict[str, list[ReferenceTrial]] = {}
    for (set_name, number), rows in table.groupby(["set", "trial"], sort=True):
        data = {name: rows[name].to_numpy(dtype=float) for name in table.columns[2:]
                if not rows[name].isna().all()}
        columns = tuple(name for name in (n.strip() for n in REFERENCE_COLUMNS) if name in data)
        out.setdefault(str(set_name), []).append(ReferenceTrial(path, int(number), columns, data))
    return out
