"""What an experiment directory's runs show, and the rules that turn it into verdicts.

:func:`collect` reads DIR's finished runs into :class:`VariantStats` (one per variant, its runs'
:class:`RunResult`); :func:`rank` names a winner and :func:`check_finding` judges each of a
spec's findings by one rule per kind (:data:`VERDICTS`), with the evidence in words. Rendering
(tables, figures, markdown, HTML) is :mod:`lunar_dqn.apps.experiments.report`'s.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lunar_dqn.apps.experiments.runner import MANIFEST, RUNS, read_manifest
from lunar_dqn.apps.experiments.specs import finding_pairs
from lunar_dqn.core.stats import MEAN_WINDOW, SOLVED_AT, bootstrap_ci, iqm
from lunar_dqn.errors import RunDirError
from lunar_dqn.io import rundir
from lunar_dqn.io.plots import rolling_mean


@dataclass
class RunResult:
    id: str
    seed: int
    test_mean: float | None          # None: diverged
    test_rewards: list[list[float]]  # (trials, episodes)
    train_rewards: np.ndarray        # per episode
    episode_steps: np.ndarray        # env steps at the end of each episode
    last100: float
    solve_episode: float             # episodes until the 100-episode mean first reached 200 (inf: never)
    solve_steps: float
    wall_s: float                    # when its training ended, within its population
    env_steps: int
    diverged: bool
    window: int = MEAN_WINDOW        # training episodes that ``last100`` averages (fewer where the run had fewer)


@dataclass
class VariantStats:
    label: str
    runs: list[RunResult]
    expected: int
    test: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.test = np.array([r.test_mean for r in self.runs if r.test_mean is not None], dtype=float)

    @property
    def diverged(self) -> int:
        return sum(r.diverged for r in self.runs)

    @property
    def iqm(self) -> float:
        return iqm(self.test) if len(self.test) else -math.inf

    @property
    def ci(self) -> tuple[float, float]:
        return bootstrap_ci(self.test)

    @property
    def last100_iqm(self) -> float:
        values = np.array([r.last100 for r in self.runs if np.isfinite(r.last100)])
        return iqm(values) if len(values) else math.nan

    def median_solve(self, by: str = "episodes") -> float:
        values = [r.solve_episode if by == "episodes" else r.solve_steps for r in self.runs]
        return float(np.median(values)) if values else math.inf

    @property
    def reached(self) -> int:
        return sum(math.isfinite(r.solve_episode) for r in self.runs)

    @property
    def ever_solved(self) -> bool:
        return self.reached > 0 or bool((self.test >= SOLVED_AT).any())


def load_run(run_dir: Path, seed: int) -> RunResult:
    test = rundir.read_test(run_dir)["agents"][0]
    episodes = rundir.read_episodes(run_dir).get(0) or {key: np.zeros(0) for key in ("reward", "env_steps", "wall_s")}
    rewards, steps, walls = episodes["reward"], episodes["env_steps"], episodes["wall_s"]
    solve_episode = solve_steps = math.inf
    if len(rewards) >= MEAN_WINDOW:
        mean = rolling_mean(rewards, MEAN_WINDOW)
        hit = np.nonzero((np.arange(len(rewards)) >= MEAN_WINDOW - 1) & (mean >= SOLVED_AT))[0]
        if len(hit):
            solve_episode, solve_steps = float(hit[0] + 1), float(steps[hit[0]])
    diverged = bool(test.get("diverged"))
    return RunResult(run_dir.name, seed, None if diverged or "mean" not in test else float(test["mean"]),
                     test.get("rewards", []), rewards, steps,
                     float(np.mean(rewards[-MEAN_WINDOW:])) if len(rewards) else math.nan,
                     solve_episode, solve_steps, float(walls[-1]) if len(walls) else math.nan,
                     int(test.get("env_steps", 0)), diverged, min(MEAN_WINDOW, len(rewards)))


def collect(out: Path) -> dict[str, dict[str, Any]]:
    """{experiment: {"entry": manifest entry, "variants": [VariantStats]}} from DIR."""
    if not (out / MANIFEST).is_file():
        raise RunDirError(f"{out} holds no experiment ({MANIFEST} missing); give a directory made by "
                          "`lunar-dqn experiment run` or `lunar-dqn reproduce`")
    manifest = read_manifest(out)
    result: dict[str, dict[str, Any]] = {}
    for name, entry in manifest["experiments"].items():
        by_variant: dict[str, list[dict[str, Any]]] = {}
        for run in entry["runs"]:
            by_variant.setdefault(run["variant"], []).append(run)
        variants = []
        for label, runs in by_variant.items():
            done = [load_run(out / RUNS / r["id"], r["seed"]) for r in runs
                    if (out / RUNS / r["id"] / rundir.TEST).is_file()]
            variants.append(VariantStats(label, done, len(runs)))
        result[name] = {"entry": entry, "variants": variants}
    return result


def alike(a: RunResult, b: RunResult) -> bool:
    """Whether two runs trained and tested alike, episode for episode (rewards of every training
    episode, env steps, and every test episode's reward); runs without training episodes never are."""
    return (len(a.train_rewards) > 0 and np.array_equal(a.train_rewards, b.train_rewards)
            and np.array_equal(a.episode_steps, b.episode_steps) and a.test_rewards == b.test_rewards)


def alike_variants(variants: list[VariantStats]) -> list[tuple[str, str, list[int]]]:
    """(a, b, seeds) for each pair of variants, in their order, whose runs of every seed they both
    have trained and tested alike (:func:`alike`): the setting between them never took effect in
    those runs (e.g. an ε floor below where ε's decay reaches), so no number of seeds tells them apart."""
    by_seed = [({r.seed: r for r in v.runs}, v.label) for v in variants]
    pairs = []
    for (mine, a), (theirs, b) in itertools.combinations(by_seed, 2):
        shared = sorted(mine.keys() & theirs.keys())
        if shared and all(alike(mine[seed], theirs[seed]) for seed in shared):
            pairs.append((a, b, shared))
    return pairs


# A verdict needs evidence. A claim about variants is judged only when each of them has at least
# MIN_SEEDS_CLAIM completed (non-diverged) seeds (for "never solved" a diverged run counts as well:
# it stopped without ever working, which is what that claim says), a winner is named only when
# every variant has at least MIN_SEEDS_WINNER, and then only from 95% bootstrap intervals (over
# seeds) that lie wholly on one side: of the 200 threshold ("solved") or of each other ("better",
# "faster", "best", the winner); "never solved" holds when no run reached 200, in training or the
# test. Anything else, ties included, is "cannot tell", with the reason. With few seeds a
# percentile interval spans about the seeds' range, so "holds" means every seed agrees.
MIN_SEEDS_CLAIM = 3
MIN_SEEDS_WINNER = 3  # as for a claim: from 2 seeds a bootstrap interval is only their range
HOLDS = "holds"
DOES_NOT_HOLD = "does not hold"
CANNOT_TELL = "cannot tell"


def seeds_text(n: int) -> str:
    return f"{n} seed{'s' if n != 1 else ''}"


def _counted(v: VariantStats, kind: str = "") -> int:
    """The seeds of ``v`` that a claim of ``kind`` can judge: its tested runs, and for "never_solved"
    its diverged runs too (a diverged agent stopped without working; it has no test to count)."""
    return len(v.test) + v.diverged if kind == "never_solved" else len(v.test)


def _too_few(variants: list[VariantStats], need: int, kind: str = "") -> str | None:
    """Why ``variants`` cannot carry a verdict of ``kind`` (None when each has ``need`` seeds that
    count, see :func:`_counted`)."""
    short = [v for v in variants if _counted(v, kind) < need]
    if not short:
        return None
    listed = ", ".join(f"{v.label}: {_counted(v, kind)}" for v in short)
    return f"needs at least {seeds_text(need)} per variant ({listed}); rerun with --seeds {need} or more"


def _unfinished(variants: list[VariantStats]) -> str | None:
    """Why no variant can be called the best yet: some have not finished all their planned runs
    (None when all have). A partial experiment names no winner: the missing variant may be it."""
    short = [v for v in variants if len(v.runs) < v.expected]
    if not short:
        return None
    listed = ", ".join(f"{v.label}: {len(v.runs)} of {v.expected}" for v in short[:4]) + (
        " and more" if len(short) > 4 else "")
    return f"not every variant has finished its runs ({listed})"


def _ci_text(v: VariantStats) -> str:
    if len(v.test) == 1:  # as the report's tables say it
        return f"{v.label}: IQM {num_text(v.iqm)} (1 seed: no interval)"
    lo, hi = v.ci
    return f"{v.label}: IQM {num_text(v.iqm)} [{num_text(lo)}, {num_text(hi)}]"


def rank(variants: list[VariantStats]) -> tuple[VariantStats | None, str]:
    """(winner, why): the variant with the highest test IQM whose 95% interval lies above every other
    variant's interval, or (None, the reason no winner can be named)."""
    ranked = sorted((v for v in variants if len(v.test)), key=lambda v: (v.iqm, -v.median_solve()), reverse=True)
    if not ranked:
        return None, "no completed runs yet"
    if len(ranked) == 1:
        return None, f"only {ranked[0].label} has completed runs"
    unfinished = _unfinished(variants)
    if unfinished:
        return None, unfinished
    short = _too_few(ranked, MIN_SEEDS_WINNER)
    if short:
        return None, f"a winner {short}"
    top, rest = ranked[0], ranked[1:]
    if any(v.iqm == top.iqm for v in rest):
        tied = ", ".join(v.label for v in ranked if v.iqm == top.iqm)
        return None, f"{tied} are tied at a test IQM of {num_text(top.iqm)}"
    overlapping = [v for v in rest if v.ci[1] >= top.ci[0]]
    if overlapping:
        return None, (f"the highest, {_ci_text(top)}, overlaps "
                      + ", ".join(_ci_text(v) for v in overlapping[:3])
                      + (" and more" if len(overlapping) > 3 else ""))
    return top, ""


def winner(variants: list[VariantStats]) -> VariantStats | None:
    """The variant clearly best on the test (see :func:`rank`), or None."""
    return rank(variants)[0]


def _above(a: tuple[float, float], b: tuple[float, float]) -> bool:
    """Interval a lies wholly above interval b."""
    return a[0] > b[1]


def _solve_ci(v: VariantStats, by: str) -> tuple[float, float]:
    """95% bootstrap interval of the median steps (or episodes) to solve; runs that never solved
    count as never (inf)."""
    big = 1e300
    values = np.array([r.solve_episode if by == "episodes" else r.solve_steps for r in v.runs], dtype=float)
    lo, hi = bootstrap_ci(np.where(np.isinf(values), big, values), statistic=np.median)
    return tuple(math.inf if x >= big else x for x in (lo, hi))  # type: ignore[return-value]


def check_finding(finding: dict[str, Any], variants: list[VariantStats]) -> tuple[str, str]:
    """(verdict, evidence): verdict is "holds", "does not hold" or "cannot tell" (see MIN_SEEDS_CLAIM)."""
    kind, items = finding_pairs(finding)
    by = {v.label: v for v in variants}
    names = [n for item in items for n in (item if isinstance(item, list) else [item])]
    missing = [n for n in dict.fromkeys(names) if n not in by or not by[n].runs]
    if missing:
        return CANNOT_TELL, f"no completed runs of {', '.join(missing)}"
    involved = [by[n] for n in dict.fromkeys(names)]
    if kind == "best":
        unfinished = _unfinished(variants)
        if unfinished:
            return CANNOT_TELL, unfinished
        involved = [v for v in variants if v.runs]
    short = _too_few(involved, MIN_SEEDS_CLAIM, kind)
    if short:
        runs = _what_the_runs_show(kind, [by[n] for n in dict.fromkeys(names)])
        return CANNOT_TELL, f"a verdict {short}" + (f"; what the runs there are show: {runs}" if runs else "")
    return VERDICTS[kind](by, items, involved, finding)


def _what_the_runs_show(kind: str, variants: list[VariantStats]) -> str:
    """For a claim too few seeds can judge: how many of its runs agree, run by run ("4 of 4 runs
    tested at or above 200"), which is what 2 seeds can show (not what a third would do)."""
    runs = [r for v in variants for r in v.runs]
    if not runs or kind not in ("solved", "never_solved"):
        return ""
    tested = [r for r in runs if r.test_mean is not None]
    diverged = sum(r.diverged for r in runs)
    if kind == "solved":
        at = sum(r.test_mean >= SOLVED_AT for r in tested)
        return (f"{at} of {len(tested)} tested runs at or above 200"
                + (f", and {diverged} diverged" if diverged else ""))
    never = sum(not math.isfinite(r.solve_episode) and (r.test_mean is None or r.test_mean < SOLVED_AT)
                for r in runs)
    return (f"{never} of {len(runs)} runs never reached 200, in training or the test"
            + (f" ({diverged} diverged)" if diverged else ""))


Verdict = tuple[str, str]  # (verdict, evidence)


def _solved(by: dict[str, VariantStats], items: list[str], _involved: list[VariantStats], _f: dict) -> Verdict:
    evidence = "; ".join(_ci_text(by[n]) for n in items)
    if all(by[n].ci[0] >= SOLVED_AT for n in items):
        return HOLDS, evidence + " (every interval at or above 200)"
    if any(by[n].ci[1] < SOLVED_AT for n in items):
        return DOES_NOT_HOLD, evidence + " (an interval below 200)"
    return CANNOT_TELL, evidence + " (an interval straddles 200)"


def _never_solved(by: dict[str, VariantStats], items: list[str], _involved: list[VariantStats], _f: dict) -> Verdict:
    evidence = "; ".join(_never_text(by[n]) for n in items)
    if any(by[n].ever_solved for n in items):
        return DOES_NOT_HOLD, evidence
    return HOLDS, evidence + " (no run reached 200)"


def _never_text(v: VariantStats) -> str:
    """A variant's evidence for "never solved": its test, its diverged runs, how many reached 200."""
    diverged = f"{v.diverged} of {len(v.runs)} diverged, " if v.diverged else ""
    tested = (f"{_ci_text(v)}, best test mean {num_text(v.test.max())}, " if len(v.test)
              else f"{v.label}: no test, ")
    return f"{tested}{diverged}{v.reached}/{len(v.runs)} reached 200 in training"


def _best(by: dict[str, VariantStats], items: list[str], involved: list[VariantStats], _f: dict) -> Verdict:
    outside = [v for v in involved if v.label not in items]
    inside = [by[n] for n in items]
    evidence = "; ".join(_ci_text(v) for v in sorted(involved, key=lambda v: v.iqm, reverse=True)[:4])
    if not outside:
        return HOLDS, evidence + " (no other variant)"
    if any(all(_above(v.ci, o.ci) for o in outside) for v in inside):
        return HOLDS, evidence + " (an interval above every other variant's)"
    if any(all(_above(o.ci, v.ci) for v in inside) for o in outside):
        return DOES_NOT_HOLD, evidence + " (another variant's interval lies above)"
    return CANNOT_TELL, evidence + " (the intervals overlap)"


def _better(by: dict[str, VariantStats], items: list[list[str]], _involved: list[VariantStats], _f: dict) -> Verdict:
    evidence = "; ".join(f"{_ci_text(by[a])} vs {_ci_text(by[b])}" for a, b in items)
    if all(_above(by[a].ci, by[b].ci) for a, b in items):
        return HOLDS, evidence
    if any(_above(by[b].ci, by[a].ci) for a, b in items):
        return DOES_NOT_HOLD, evidence + " (an interval of the second lies above the first's)"
    return CANNOT_TELL, evidence + " (the intervals overlap or tie)"


def _faster(by: dict[str, VariantStats], items: list[list[str]], _involved: list[VariantStats],
            finding: dict) -> Verdict:
    metric = finding.get("by", "episodes")
    unit = "episodes" if metric == "episodes" else "env steps"
    parts, verdicts = [], []
    for a, b in items:
        ca, cb = _solve_ci(by[a], metric), _solve_ci(by[b], metric)
        sa, sb = by[a].median_solve(metric), by[b].median_solve(metric)
        parts.append(f"{a} {steps_text(sa)} [{steps_text(ca[0])}, {steps_text(ca[1])}] vs {b} {steps_text(sb)} "
                     f"[{steps_text(cb[0])}, {steps_text(cb[1])}] {unit}")
        if math.isinf(sa) and math.isinf(sb):
            verdicts.append(None)
        else:
            verdicts.append(True if ca[1] < cb[0] else False if cb[1] < ca[0] else None)
    evidence = "; ".join(parts) + " (median until the 100-episode mean reached 200, 95% interval)"
    if all(v is True for v in verdicts):
        return HOLDS, evidence
    if any(v is False for v in verdicts):
        return DOES_NOT_HOLD, evidence
    return CANNOT_TELL, evidence + " (the intervals overlap, or neither reached 200)"


def _similar(by: dict[str, VariantStats], items: list[list[str]], _involved: list[VariantStats], _f: dict) -> Verdict:
    evidence = "; ".join(f"{_ci_text(by[a])} vs {_ci_text(by[b])}" for a, b in items)
    if all(not _above(by[a].ci, by[b].ci) and not _above(by[b].ci, by[a].ci) for a, b in items):
        return HOLDS, evidence + " (the intervals overlap: no difference detected)"
    return DOES_NOT_HOLD, evidence + " (disjoint intervals)"


# one rule per finding kind of lunar_dqn.apps.experiments.specs.FINDING_KINDS (tests check they agree)
VERDICTS: dict[str, Callable[..., Verdict]] = {"solved": _solved, "never_solved": _never_solved, "best": _best,
                                               "better": _better, "faster": _faster, "similar": _similar}


def num_text(x: float) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "–"
    if math.isinf(x):
        return "none" if x < 0 else "never"
    return f"{x:.1f}"


def steps_text(x: float) -> str:
    return "never" if math.isinf(x) else f"{x:,.0f}"
