"""The learning-modes report (config/modes.yaml): a table, figures and one finding per comparison.

Written by ``analyze`` into ``<out>/modes/`` whenever the conditions of a run
use more than one ``brain.learning_mode``. Conditions are grouped by team
composition and memory setting; within a group there is a line per mode.

Efficiency figures, per trial, from the last row:

- messages = queries sent + responses sent;
- subtrees taken = direct + buffered + passive grafts, plus qra's borrowings
  (a borrowed subtree is a received subtree put to use, though not kept);
- messages per subtree = messages / subtrees taken (undefined with none);
- messages per target = messages / targets delivered.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ephem_analysis.aggregate import Condition
from ephem_analysis.stats import mean_ci, not_enough, welch

__all__ = ["EFFICIENCY", "MODE_ORDER", "learning_mode", "modes_compared", "write_modes_report"]

MODE_ORDER = ("none", "qra", "qru", "eu", "ebu")
MODE_COLOURS = {"none": "#7f7f7f", "qra": "#ff7f0e", "qru": "#1f77b4", "eu": "#2ca02c", "ebu": "#d62728"}
MODE_NAMES = {"none": "no interaction", "qra": "query-response-action", "qru": "query-response-update",
              "eu": "eavesdrop-update", "ebu": "eavesdrop-buffer-update"}


def learning_mode(condition: Condition) -> str:
    brain = condition.spec.get("brain") or {}
    return str(brain.get("learning_mode") or ("qru" if brain.get("sharing", True) else "none"))


def memory_label(condition: Condition) -> str:
    brain = condition.spec.get("brain") or {}
    duration, size = brain.get("memory_duration"), brain.get("memory_size")
    if duration is None and size is None:
        return "unlimited"
    if duration is None:
        return f"unlimited duration, size {size}"
    name = f"T{duration // 1000}K" if duration % 1000 == 0 else f"{duration} it"
    return name if size is None else f"{name}, size {size}"


def composition(condition: Condition) -> str:
    kinds = str(condition.spec.get("kinds", ""))
    counts = {k: kinds.count(k) for k in "IMRGYB" if kinds.count(k)}
    return " + ".join(f"{n} {k}" for k, n in counts.items())


def modes_compared(conditions: dict[str, Condition]) -> bool:
    """Whether the run compares learning modes: two or more that interact.

    The paper's study has one (qru) beside its no-interaction floor NL (none): a
    floor, not a comparison of modes, and its own report already says what NL shows.
    """
    return len({learning_mode(c) for c in conditions.values()} - {"none"}) > 1


# ------------------------------------------------------------------ per-trial figures


def _last(trial: Any, column: str) -> float:
    return float(trial.rows[-1].get(column, 0.0))


def messages(trial: Any) -> float:
    return _last(trial, "queries_sent") + _last(trial, "responses_sent")


def subtrees_taken(trial: Any) -> float:
    return sum(_last(trial, c) for c in ("learned_direct", "learned_buffered", "learned_passive", "borrowed"))


def per(numerator: float, denominator: float) -> float:
    return numerator / denominator if denominator > 0 else math.nan


EFFICIENCY: dict[str, Callable[[Any], float]] = {
    "messages": messages,
    "per_subtree": lambda t: per(messages(t), subtrees_taken(t)),
    "per_target": lambda t: per(messages(t), _last(t, "delivered")),
    "direct": lambda t: _last(t, "learned_direct"),
    "passive": lambda t: _last(t, "learned_passive"),
    "buffered": lambda t: _last(t, "learned_buffered"),
    "borrowed": lambda t: _last(t, "borrowed"),
    "peak_knowledge": lambda t: max(float(r["knowledge_pct"]) for r in t.rows),
    # Knowledge% averaged over the rows of the trial (the area under its curve): unlike the final value
    # it does not depend on whether the memory has just forgotten at the end of the trial.
    "mean_knowledge": lambda t: float(np.mean([float(r["knowledge_pct"]) for r in t.rows])),
    "buffer_occupancy": lambda t: float(np.mean([r.get("buffer_occupancy", 0.0) for r in t.rows])),
}


def values(condition: Condition, figure: str) -> list[float]:
    if figure in EFFICIENCY:
        return [EFFICIENCY[figure](t) for t in condition.trials]
    return condition.values(figure)


def _pm(values_: Sequence[float], digits: int = 1) -> str:
    mean, half, n = mean_ci(values_)
    if n == 0:
        return "–"
    text = f"{mean:.{digits}f}" + (f" ± {half:.{digits}f}" if math.isfinite(half) else "")
    return text if n == len(values_) else f"{text} ({n}/{len(values_)})"


# ------------------------------------------------------------------ grouping

@dataclass
class Group:
    composition: str
    memory: str
    by_mode: dict[str, Condition]

    @property
    def title(self) -> str:
        return f"{self.composition}, memory {self.memory}"


def groups_of(conditions: dict[str, Condition]) -> list[Group]:
    found: dict[tuple[str, str], dict[str, Condition]] = {}
    for condition in conditions.values():
        found.setdefault((composition(condition), memory_label(condition)), {})[learning_mode(condition)] = condition
    ordered = sorted(found.items(), key=lambda kv: (-max(len(c.trials) for c in kv[1].values()), kv[0]))
    return [Group(comp, mem, dict(sorted(modes.items(), key=lambda m: MODE_ORDER.index(m[0])
                                         if m[0] in MODE_ORDER else 99)))
            for (comp, mem), modes in ordered]


TABLE_HEADER = ["condition", "mode", "memory", "trials", "final Knowledge%", "mean Knowledge%", "50 % of targets at",
                "90 % of targets at", "final targets", "messages per subtree taken", "messages per target",
                "direct / passive / buffered / borrowed"]


def table_rows(group: Group) -> list[list[str]]:
    rows = []
    for mode, c in group.by_mode.items():
        learned = " / ".join(f"{np.mean(values(c, f)):.0f}" for f in ("direct", "passive", "buffered", "borrowed"))
        rows.append([c.name, mode, group.memory, str(len(c.trials)), _pm(values(c, "final_knowledge")),
                     _pm(values(c, "mean_knowledge")),
                     _pm(values(c, "t50"), 0), _pm(values(c, "t90"), 0), _pm(values(c, "final_targets")),
                     _pm(values(c, "per_subtree"), 2), _pm(values(c, "per_target"), 2), learned])
    return rows


# ------------------------------------------------------------------ findings


@dataclass
class Comparison:
    claim: str
    rule: str
    better: str  # the mode expected to be better
    worse: str
    figures: tuple[tuple[str, int], ...]  # (figure, +1 higher is better / -1 lower is better)


COMPARISONS = (
    Comparison("Acting on an answer without keeping it (qra) collects more targets than no interaction (none).",
               "mean targets (the targets curve averaged over the trial) of qra minus none: 95 % CI above 0.",
               "qra", "none", (("mean_targets", 1),)),
    Comparison("Keeping what is received (qru) beats using it once (qra): more knowledge, more targets.",
               "mean Knowledge% (the Knowledge% curve averaged over the trial) and mean targets of qru minus qra: "
               "both 95 % CIs above 0.", "qru", "qra", (("mean_knowledge", 1), ("mean_targets", 1))),
    Comparison("Eavesdropping (eu) spreads knowledge further and cheaper than asking alone (qru).",
               "mean Knowledge% of eu minus qru: 95 % CI above 0; messages per subtree taken of eu "
               "minus qru: CI below 0.", "eu", "qru", (("mean_knowledge", 1), ("per_subtree", -1))),
    Comparison("Buffering overheard answers (ebu) spreads knowledge further and cheaper than asking alone (qru).",
               "mean Knowledge% of ebu minus qru: 95 % CI above 0; messages per subtree taken of ebu "
               "minus qru: CI below 0.", "ebu", "qru", (("mean_knowledge", 1), ("per_subtree", -1))),
    Comparison("Grafting overheard answers at once (eu) gives more knowledge than buffering them until needed "
               "(ebu).", "mean Knowledge% of eu minus ebu: 95 % CI above 0.", "eu", "ebu",
               (("mean_knowledge", 1),)),
    Comparison("Grafting overheard answers at once (eu) collects targets faster than buffering them (ebu).",
               "mean targets of eu minus ebu: 95 % CI above 0.", "eu", "ebu", (("mean_targets", 1),)),
)


def difference(a: Condition, b: Condition, figure: str) -> tuple[float, float, str]:
    """(mean of a - b, 95 % CI half-width, method) of a per-trial figure.

    Conditions of one experiment share their trials' seeds (common random
    numbers: the same initial layouts), so when every seed of a has a trial
    in b the trials are paired and the CI is Student's on the per-seed
    differences; otherwise Welch's.
    """
    seeds_a = {t.spec.get("seed"): v for t, v in zip(a.trials, values(a, figure), strict=True)}
    seeds_b = {t.spec.get("seed"): v for t, v in zip(b.trials, values(b, figure), strict=True)}
    if None not in seeds_a and set(seeds_a) == set(seeds_b) and len(seeds_a) == len(a.trials) == len(b.trials):
        diffs = [seeds_a[s] - seeds_b[s] for s in seeds_a]
        if all(math.isfinite(d) for d in diffs):
            mean, half, _ = mean_ci(diffs)
            return mean, (0.0 if len(set(diffs)) == 1 and len(diffs) > 1 else half), "paired"
    diff, half = welch(values(a, figure), values(b, figure))
    return diff, half, "Welch"


def _difference(group: Group, comparison: Comparison) -> tuple[list[str], bool] | None:
    a, b = group.by_mode.get(comparison.better), group.by_mode.get(comparison.worse)
    if a is None or b is None:
        return None
    parts, ok = [], True
    for figure, sign in comparison.figures:
        diff, half, method = difference(a, b, figure)
        passed = math.isfinite(diff) and math.isfinite(half) and sign * diff > half
        ok = ok and passed
        too_few = not_enough(min(len(a.trials), len(b.trials)))
        parts.append(f"{figure} {diff:+.2f} ± {half:.2f} ({method}, n={len(a.trials)}/{len(b.trials)}; "
                     + (f"{too_few})" if too_few else "holds)" if passed else "does not hold)"))
    return parts, ok


def group_verdict(groups: Sequence[Group], held: Sequence[bool], modes: Sequence[str]) -> str:
    """holds / partly holds / does not hold, or not enough trials when a group compared has too few."""
    n = min(len(g.by_mode[m].trials) for g in groups for m in modes if m in g.by_mode)
    too_few = not_enough(n)
    if too_few:
        return too_few
    return "holds" if all(held) else ("partly holds" if any(held) else "does not hold")


def findings(groups: Sequence[Group]) -> list[str]:
    lines: list[str] = []
    for number, comparison in enumerate(COMPARISONS, start=1):
        results = [(g, r) for g in groups if (r := _difference(g, comparison)) is not None]
        lines += [f"### {number}. {comparison.claim}", "", f"Rule: {comparison.rule} Checked in every group "
                  "that has both modes; holds if it holds in all of them, partly if in some. CIs: paired by seed (the "
                  "conditions share their trials' seeds) when both have the same seeds, else Welch's.", ""]
        if not results:
            lines += ["Not tested: no group has both modes.", ""]
            continue
        held = [ok for _, (_, ok) in results]
        verdict = group_verdict([g for g, _ in results], held, (comparison.better, comparison.worse))
        counted = f"{sum(held)} of {len(held)} groups" if verdict.startswith(("holds", "partly", "does")) \
            else f"{len(held)} group(s) compared"
        lines.append(f"**{verdict[0].upper() + verdict[1:]}** ({counted}).")
        lines.append("")
        lines += [f"- {g.title}: " + "; ".join(parts) for g, (parts, _) in results]
        lines.append("")
    lines += memory_findings(groups)
    return lines


def memory_findings(groups: Sequence[Group]) -> list[str]:
    """Per mode: does the T5K memory lower the final Knowledge% against unlimited memory?"""
    by_comp: dict[str, dict[str, Group]] = {}
    for g in groups:
        by_comp.setdefault(g.composition, {})[g.memory] = g
    lines = [f"### {len(COMPARISONS) + 1}. Ephemeral memory (T5K) costs knowledge in the modes that keep it.",
             "", "Rule: per mode, mean Knowledge% with unlimited memory minus with the ephemeral setting: "
             "95 % CI above 0 for qru, eu and ebu; none and qra keep nothing, so there the difference "
             "must be exactly 0.", ""]
    tested = False
    for comp, memories in by_comp.items():
        unlimited = memories.get("unlimited")
        for memory, g in memories.items():
            if g is unlimited or unlimited is None:
                continue
            for mode, c in g.by_mode.items():
                u = unlimited.by_mode.get(mode)
                if u is None:
                    continue
                tested = True
                diff, half, method = difference(u, c, "mean_knowledge")
                expected_zero = mode in ("none", "qra")
                ok = (diff == 0.0) if expected_zero else (math.isfinite(half) and diff > half)
                too_few = None if expected_zero else not_enough(min(len(u.trials), len(c.trials)))
                lines.append(f"- {comp}, {mode}: unlimited minus {memory} = {diff:+.1f} ± {half:.1f} "
                             f"Knowledge% ({method}, n={len(u.trials)}/{len(c.trials)}; "
                             f"{too_few or ('holds' if ok else 'does not hold')})")
    if not tested:
        lines.append("Not tested: no composition has both memory settings.")
    return lines + [""]


# ------------------------------------------------------------------ figures and files


def plot_groups(path: Path, groups: Sequence[Group], column: str, label: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(groups), figsize=(5.6 * len(groups), 4.3), squeeze=False, sharey=True)
    for ax, group in zip(axes[0], groups, strict=True):
        for mode, condition in group.by_mode.items():
            x, mean, half = condition.curve(column)
            colour = MODE_COLOURS.get(mode, "#000000")
            ax.plot(x, mean, color=colour, lw=1.6, label=f"{mode} (n={len(condition.trials)})")
            band = np.isfinite(half)
            if band.any():
                # clipped to what the quantity can be (a t band of 2-3 trials reaches far beyond it)
                low = np.maximum(mean - np.where(band, half, 0), 0.0)
                high = mean + np.where(band, half, 0)
                if column == "knowledge_pct":
                    high = np.minimum(high, 100.0)
                ax.fill_between(x, low, high, where=band, color=colour, alpha=0.18, lw=0)
        ax.set_title(group.title, fontsize=10)
        ax.legend(fontsize=7, loc="best")
        ax.set_xlabel("iterations")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel(label)
    fig.suptitle(f"{label} by learning mode (mean, 95 % band)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)


def _md_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)] + ["| " + " | ".join(r) + " |" for r in rows]


def write_modes_report(out: Path, conditions: dict[str, Condition], ran: str = "") -> Path:
    """Write ``report.md``, ``modes_table.csv``, ``knowledge.png``, ``targets.png`` and ``learning.png``."""
    out.mkdir(parents=True, exist_ok=True)
    groups = groups_of(conditions)
    plot_groups(out / "knowledge.png", groups, "knowledge_pct", "Knowledge %")
    plot_groups(out / "targets.png", groups, "delivered", "targets collected")
    plot_groups(out / "learning.png", groups, "grafted", "subtrees grafted (cumulative)")
    with open(out / "modes_table.csv", "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(["group", *TABLE_HEADER])
        for g in groups:
            writer.writerows([g.title, *row] for row in table_rows(g))
    lines = ["# Learning modes", ""]
    if ran:
        lines += [ran, ""]
    lines += ["Modes (`brain.learning_mode`, docs/brain.md): "
              + "; ".join(f"`{m}` {n}" for m, n in MODE_NAMES.items()) + ".", "",
              "Mean ± 95 % CI over trials. Mean Knowledge%: the Knowledge% curve averaged over the trial. Times: first iteration (row every 100) with 50 % / 90 % of the targets "
              "delivered; `(k/n)`: only k of n trials got there. Messages = queries + responses sent; subtrees "
              "taken = direct + passive + buffered grafts + qra borrowings. The last column gives per-trial means.",
              ""]
    for g in groups:
        lines += [f"## {g.title}", ""] + _md_table(TABLE_HEADER, table_rows(g)) + [""]
    lines += ["![Knowledge%](knowledge.png)", "", "![Targets collected](targets.png)", "",
              "![Subtrees grafted](learning.png)", "", "## Findings", ""]
    lines += findings(groups)
    qra = [c for c in conditions.values() if learning_mode(c) == "qra"]
    if qra:
        above = [c.name for c in qra if max(values(c, "peak_knowledge")) > max(c.values("initial_knowledge"))]
        lines += ["### qra keeps nothing", "",
                  "Rule: in every qra trial, Knowledge% never rises above its value at iteration 0 (innate).", "",
                  ("**Holds** in every qra trial." if not above else f"**Does not hold** in {', '.join(above)}."),
                  ""]
    (out / "report.md").write_text("\n".join(lines), encoding="utf-8")
    return out / "report.md"
