"""The study's three findings (BRIEF section 1): for each, a table, a rule, and a verdict on the data."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from ephem_analysis.aggregate import Condition
from ephem_analysis.stats import MIN_TRIALS, mean_ci, not_enough, spearman, welch
from ephem_analysis.study import DURATION_CONDITIONS, SIZE_CONDITIONS

__all__ = ["TABLE_HEADER", "Finding", "table_row", "finding_baseline", "finding_duration", "finding_size"]


@dataclass
class Finding:
    number: int
    claim: str
    rule: str
    verdict: str  # supported / partly supported / not supported / not tested / not enough trials (n = ...)
    sentence: str
    table: list[list[str]]
    header: list[str]
    details: list[str] = field(default_factory=list)


def _pm(mean: float, half: float, digits: int = 1) -> str:
    if not math.isfinite(mean):
        return "–"
    text = f"{mean:.{digits}f}"
    return text + (f" ± {half:.{digits}f}" if math.isfinite(half) else "")


def _time(condition: Condition, figure: str) -> str:
    values = condition.values(figure)
    mean, half, n = mean_ci(values)
    if n == 0:
        return f"not reached (0/{len(values)})"
    text = _pm(mean, half, 0)
    return text if n == len(values) else f"{text} ({n}/{len(values)} reached)"


TABLE_HEADER = ["condition", "trials", "Knowledge% at 0", "final Knowledge%", "final targets",
                "mean targets", "50 % of targets at", "90 % of targets at", "queries / responses"]


def table_row(condition: Condition, extra: Sequence[str] = ()) -> list[str]:
    return [
        condition.name,
        str(len(condition.trials)),
        _pm(*condition.stat("initial_knowledge")[:2]),
        _pm(*condition.stat("final_knowledge")[:2]),
        _pm(*condition.stat("final_targets")[:2]),
        _pm(*condition.stat("mean_targets")[:2]),
        _time(condition, "t50"),
        _time(condition, "t90"),
        f"{condition.stat('queries')[0]:.0f} / {condition.stat('responses')[0]:.0f}",
        *extra,
    ]


def _significant(diff: float, half: float) -> bool:
    return math.isfinite(diff) and math.isfinite(half) and abs(diff) > half


def _too_few(number: int, claim: str, rule: str, group: Sequence[Condition], rows: list[list[str]],
             header: list[str]) -> Finding | None:
    """The finding's verdict when a condition it compares has fewer trials than its rule needs."""
    n = min(len(c.trials) for c in group)
    verdict = not_enough(n)
    if verdict is None:
        return None
    short = ", ".join(f"{c.name} {len(c.trials)}" for c in group if len(c.trials) < MIN_TRIALS)
    return Finding(number, claim, rule, verdict, f"Trials per condition: {short}; run more trials (sweep --trials "
                   f"{MIN_TRIALS} resumes the run and adds them) to judge finding {number}.", rows, header)


def _verdict(passed: Sequence[bool]) -> str:
    if all(passed):
        return "supported"
    return "partly supported" if any(passed) else "not supported"


def finding_duration(conditions: dict[str, Condition]) -> Finding:
    claim = "The longer the memory duration, the higher Knowledge% and targets collected."
    rule = ("For each of final Knowledge% and mean targets collected (the targets-collected curve averaged over "
            "the trial, i.e. the area under it: higher when collecting faster): Spearman's rank correlation "
            "between memory duration and the per-trial value is >= 0.5, and the longest duration beats the "
            "shortest (Welch 95 % CI of the difference of means excludes 0). Supported if both metrics pass, "
            "partly if one does.")
    group = sorted((conditions[n] for n in DURATION_CONDITIONS if n in conditions),
                   key=lambda c: c.spec["brain"]["memory_duration"])
    rows = [table_row(c, [str(c.spec["brain"]["memory_duration"])]) for c in group]
    header = TABLE_HEADER + ["memory duration"]
    if len(group) < 2:
        return Finding(1, claim, rule, "not tested",
                       f"It needs at least two of {', '.join(DURATION_CONDITIONS)}, the run has "
                       f"{', '.join(c.name for c in group) or 'none'}.", rows, header)
    too_few = _too_few(1, claim, rule, group, rows, header)
    if too_few is not None:
        return too_few
    passed, details = [], []
    for figure, label in (("final_knowledge", "final Knowledge%"), ("mean_targets", "mean targets")):
        x = [c.spec["brain"]["memory_duration"] for c in group for _ in c.figures]
        y = [v for c in group for v in c.values(figure)]
        rho = spearman(x, y)
        diff, half = welch(group[-1].values(figure), group[0].values(figure))
        ok = math.isfinite(rho) and rho >= 0.5 and diff > 0 and _significant(diff, half)
        passed.append(ok)
        details.append(f"{label}: Spearman ρ = {rho:.2f}; {group[-1].name} − {group[0].name} = "
                       f"{_pm(diff, half, 2)} → {'passes' if ok else 'fails'}")
    verdict = _verdict(passed)
    sentence = {
        "supported": "The data supports finding 1: longer memory gives both more knowledge and faster collection.",
        "partly supported": "The data partly supports finding 1: only "
        + ("Knowledge%" if passed[0] else "targets collected") + " rises clearly with memory duration.",
        "not supported": "The data does not support finding 1: neither Knowledge% nor targets collected rise "
        "clearly with memory duration.",
    }[verdict]
    return Finding(1, claim, rule, verdict, sentence, rows, header, details)


def finding_size(conditions: dict[str, Condition]) -> Finding:
    claim = "Memory size changes little, except when it is too small (M1)."
    rule = ("For each of final Knowledge% and mean targets collected: (a) among sizes >= 2 (M2, M3, M4) the "
            "spread of the condition means (max − min) is at most 10 % of the largest mean, and (b) M1 is "
            "below M2 (Welch 95 % CI of M2 − M1 excludes 0 and is positive). Supported if both hold for both "
            "metrics, partly if they hold for one.")
    group = sorted((conditions[n] for n in SIZE_CONDITIONS if n in conditions),
                   key=lambda c: c.spec["brain"]["memory_size"])
    rows = [table_row(c, [str(c.spec["brain"]["memory_size"])]) for c in group]
    header = TABLE_HEADER + ["memory size"]
    names = {c.name for c in group}
    if "M1" not in names or "M2" not in names or len(group) < 3:
        return Finding(2, claim, rule, "not tested",
                       f"It needs M1, M2 and at least one of M3, M4; the run has "
                       f"{', '.join(sorted(names)) or 'none'}.", rows, header)
    too_few = _too_few(2, claim, rule, group, rows, header)
    if too_few is not None:
        return too_few
    m1 = conditions["M1"]
    rest = [c for c in group if c.name != "M1"]
    passed, details = [], []
    for figure, label in (("final_knowledge", "final Knowledge%"), ("mean_targets", "mean targets")):
        means = [c.stat(figure)[0] for c in rest]
        spread = max(means) - min(means)
        little = spread <= 0.10 * max(abs(m) for m in means)
        diff, half = welch(conditions["M2"].values(figure), m1.values(figure))
        small_hurts = diff > 0 and _significant(diff, half)
        passed.append(little and small_hurts)
        details.append(f"{label}: spread over {', '.join(c.name for c in rest)} = {spread:.2f} "
                       f"({'≤' if little else '>'} 10 % of {max(means):.2f}); M2 − M1 = {_pm(diff, half, 2)} "
                       f"→ {'passes' if little and small_hurts else 'fails'}")
    verdict = _verdict(passed)
    sentence = {
        "supported": "The data supports finding 2: memory size matters little from 2 subtrees on, and a size of 1 "
        "clearly hurts.",
        "partly supported": "The data partly supports finding 2: it holds for "
        + ("Knowledge%" if passed[0] else "targets collected") + " only.",
        "not supported": "The data does not support finding 2 (see the checks below).",
    }[verdict]
    return Finding(2, claim, rule, verdict, sentence, rows, header, details)


def finding_baseline(conditions: dict[str, Condition]) -> Finding:
    claim = "Sharing strives towards the baseline BL."
    rule = ("For every sharing condition (all but BL and NL, with brain.sharing true): (a) its Knowledge% rises "
            "during the trial (95 % CI of the per-trial final − initial Knowledge% is above 0), and (b) if NL is in "
            "the run, it collects targets faster than NL (Welch 95 % CI of the difference of mean targets above 0). "
            "Supported if every sharing condition passes, partly if some do. The table's last two columns say how "
            "much of the gap to BL each condition closes: Knowledge% (final − initial) / (BL − initial), targets "
            "(X − NL) / (BL − NL), in %.")
    bl, nl = conditions.get("BL"), conditions.get("NL")
    sharing = [c for c in conditions.values()
               if c.name not in ("BL", "NL") and c.spec.get("brain", {}).get("sharing", True)]
    header = TABLE_HEADER + ["Knowledge gap closed", "targets gap closed"]
    rows = []
    bl_know = bl.stat("final_knowledge")[0] if bl else math.nan
    bl_targets = bl.stat("mean_targets")[0] if bl else math.nan
    nl_targets = nl.stat("mean_targets")[0] if nl else math.nan
    for c in ([bl] if bl else []) + sharing + ([nl] if nl else []):
        initial = c.stat("initial_knowledge")[0]
        gain = c.stat("final_knowledge")[0] - initial
        room = bl_know - initial
        know_closed = f"{100 * gain / room:.0f} %" if bl and c is not bl and room > 0 else "–"
        span = bl_targets - nl_targets
        targets_closed = (f"{100 * (c.stat('mean_targets')[0] - nl_targets) / span:.0f} %"
                          if bl and nl and c not in (bl, nl) and span > 0 else "–")
        rows.append(table_row(c, [know_closed, targets_closed]))
    if bl is None or not sharing:
        return Finding(3, claim, rule, "not tested",
                       "It needs BL and at least one sharing condition.", rows, header)
    too_few = _too_few(3, claim, rule, [bl, *sharing, *([nl] if nl else [])], rows, header)
    if too_few is not None:
        return too_few
    passed, details = [], []
    for c in sharing:
        rises = [f.final_knowledge - f.initial_knowledge for f in c.figures]
        mean, half, _ = mean_ci(rises)
        ok_a = mean > 0 and _significant(mean, half)
        text = f"{c.name}: Knowledge% rises by {_pm(mean, half, 2)}"
        ok_b = True
        if nl is not None:
            diff, dhalf = welch(c.values("mean_targets"), nl.values("mean_targets"))
            ok_b = diff > 0 and _significant(diff, dhalf)
            text += f"; mean targets − NL = {_pm(diff, dhalf, 2)}"
        passed.append(ok_a and ok_b)
        details.append(text + f" → {'passes' if ok_a and ok_b else 'fails'}")
    verdict = _verdict(passed)
    sentence = {
        "supported": "The data supports finding 3: every sharing condition moves towards the baseline"
        + (" and beats the no-sharing floor NL." if nl else "."),
        "partly supported": "The data partly supports finding 3: "
        + ", ".join(c.name for c, ok in zip(sharing, passed, strict=True) if ok) + " move towards the baseline, "
        + ", ".join(c.name for c, ok in zip(sharing, passed, strict=True) if not ok) + " do not.",
        "not supported": "The data does not support finding 3: no sharing condition moves clearly towards BL.",
    }[verdict]
    return Finding(3, claim, rule, verdict, sentence, rows, header, details)
