"""The paper's own numbers for its configurations, set beside ours in the report.

The paper states few numbers in its text (the 256/128 test of 283 and the 512/256 of 284, each
its best of 6 trainings); its published logs give ranges over its trainings of the 256/128 default
(``../shared/FACTS.md``, "The paper's published code", and issue 28's table). Each is compared
with our completed runs of the same variant: a best with our best and our range, a range with how
many of our runs fall inside it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lunar_dqn.apps.experiments.verdicts import (
    MIN_SEEDS_CLAIM,
    RunResult,
    VariantStats,
    num_text,
    seeds_text,
    steps_text,
)


@dataclass(frozen=True)
class PaperNumber:
    experiment: str
    variant: str
    measure: str                          # a key of MEASURES
    value: float | tuple[float, float]    # a single number (its best run) or (low, high) over its runs
    source: str                           # where the paper gives it
    glance: bool = False                  # also set beside ours at the top of the report


# measure: (what it is, in words; a run's value; how to print it)
MEASURES = {
    "test": ("test mean (10 × 100 episodes, ε = 0)", lambda r: r.test_mean, num_text),
    "last100": ("last-100 training mean", lambda r: r.last100, num_text),
    "solve_episode": ("episode when the 100-episode training mean first reached 200", lambda r: r.solve_episode,
                      steps_text),
    "solve_steps": ("env steps at that episode", lambda r: r.solve_steps, steps_text),
    "env_steps": ("env steps of the whole training", lambda r: float(r.env_steps), steps_text),
}

LOGS = "its logs, the 256/128 default's trainings"
PAPER_NUMBERS = (
    PaperNumber("netsize", "256/128", "test", 283.0, "its text: the best of 6 trainings", glance=True),
    PaperNumber("netsize", "256/128", "test", (229.0, 283.0), LOGS),
    PaperNumber("netsize", "256/128", "last100", (261.0, 279.0), LOGS),
    PaperNumber("netsize", "256/128", "solve_episode", (830.0, 1012.0), LOGS, glance=True),
    PaperNumber("netsize", "256/128", "solve_steps", (364_000.0, 463_000.0), LOGS),
    PaperNumber("netsize", "256/128", "env_steps", (690_000.0, 770_000.0), LOGS),
    PaperNumber("netsize", "512/256", "test", 284.0, "its text: the best of 6 trainings", glance=True),
    PaperNumber("netsize", "512/256", "test", (270.0, 284.0), "its logs"),
    PaperNumber("replay", "replay", "test", 283.0, "Fig 1: its best 256/128 training"),
)

HEADER = ("variant", "measure", "the paper", "ours", "here")


def _values(runs: list[RunResult], measure: str) -> np.ndarray:
    get = MEASURES[measure][1]
    values = [get(r) for r in runs]
    return np.array([v for v in values if v is not None and math.isfinite(v)], dtype=float)


def compare(number: PaperNumber, variant: VariantStats) -> list[str]:
    """One row of :data:`HEADER`: the paper's number, ours over the variant's completed runs, and
    where the paper's number lies against ours (or ours against the paper's range)."""
    words, _, show = MEASURES[number.measure]
    values = _values(variant.runs, number.measure)
    never = len(variant.runs) - len(values)   # never reached 200, or diverged before its test
    if isinstance(number.value, tuple):
        paper = f"{show(number.value[0])} – {show(number.value[1])} ({number.source})"
    else:
        paper = f"{show(number.value)} ({number.source})"
    if not len(values):
        return [variant.label, words, paper, "no run has it yet" if not variant.runs else "none of our runs",
                "cannot compare"]
    n = f"{len(values)} run{'s' if len(values) != 1 else ''}" + (f", and {never} without one" if never else "")
    ours = f"{show(values.min())} – {show(values.max())}, median {show(float(np.median(values)))} ({n})"
    if isinstance(number.value, tuple):
        low, high = number.value
        inside = int(((values >= low) & (values <= high)).sum())
        here = f"{inside} of {len(values)} of ours inside its range"
    elif values.min() <= number.value <= values.max():
        here = f"inside our range (our best {show(values.max())})"
    elif number.value > values.max():
        here = f"above our best ({show(values.max())}) by {show(number.value - values.max())}"
    else:
        here = f"below our worst ({show(values.min())}) by {show(values.min() - number.value)}"
    return [variant.label, words, paper, ours, here]


def rows(experiment: str, variants: list[VariantStats]) -> list[list[str]]:
    """The table for one experiment (header first), or [] if the paper gives no number for it."""
    by = {v.label: v for v in variants}
    found = [compare(p, by[p.variant]) for p in PAPER_NUMBERS if p.experiment == experiment and p.variant in by]
    return [list(HEADER), *found] if found else []


GLANCE_HEADER = ("", "the paper", "ours", "here")


def _ours_at_a_glance(number: PaperNumber, variant: VariantStats, row: list[str]) -> str:
    """Ours in one cell: for the test, the IQM over seeds (with its 95% interval from
    :data:`MIN_SEEDS_CLAIM` seeds on) and our best; otherwise :func:`compare`'s range and median."""
    if number.measure != "test" or not len(variant.test):
        return row[3]
    n = len(variant.test)
    lo, hi = variant.ci
    interval = f" [{num_text(lo)}, {num_text(hi)}]" if n >= MIN_SEEDS_CLAIM else ""
    return f"IQM {num_text(variant.iqm)}{interval}, best {num_text(float(variant.test.max()))} ({seeds_text(n)})"


def glance_rows(variants: dict[str, list[VariantStats]]) -> list[list[str]]:
    """The few numbers the paper states that the report's top sets beside ours (those marked
    ``glance``), header first, from ``variants`` ({experiment: its variants}, paper experiments
    only); [] where none of their variants is there."""
    found = []
    for number in PAPER_NUMBERS:
        variant = next((v for v in variants.get(number.experiment, []) if v.label == number.variant), None)
        if not number.glance or variant is None:
            continue
        row = compare(number, variant)
        found.append([f"{number.variant}: {MEASURES[number.measure][0]}", row[2],
                      _ours_at_a_glance(number, variant, row), row[4]])
    return [list(GLANCE_HEADER), *found] if found else []
