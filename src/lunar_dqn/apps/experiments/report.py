"""The experiment report: DIR/report.md and a self-contained DIR/report.html (figures inline).

The top: the paper's findings at a glance (:func:`_glance`: the headline, one figure of them, the
numbers the paper states beside ours, and a table of the findings). Per experiment: a table with a
row per variant (:func:`header`), the paper-style figures, and a paragraph that names the winner
and checks each of the paper's claims against the numbers (the rules:
:mod:`lunar_dqn.apps.experiments.verdicts`).
"""

from __future__ import annotations

import math
from datetime import datetime
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from lunar_dqn.apps import reports
from lunar_dqn.apps.experiments import paper_numbers
from lunar_dqn.apps.experiments.runner import RUNS
from lunar_dqn.apps.experiments.verdicts import (
    CANNOT_TELL,
    DOES_NOT_HOLD,
    HOLDS,
    MIN_SEEDS_CLAIM,
    RunResult,
    VariantStats,
    alike_variants,
    check_finding,
    collect,
    num_text,
    rank,
    seeds_text,
    steps_text,
)
from lunar_dqn.apps.reports import Block
from lunar_dqn.apps.specfile import format_value
from lunar_dqn.core.stats import MEAN_WINDOW, SOLVED_AT
from lunar_dqn.io import rundir
from lunar_dqn.io.plots import pyplot, rolling_mean, save_figure

FIGURES = "figures"

def last_label(variants: list[VariantStats]) -> str:
    """What the "last-100" training mean covers here: "last 100", or "last 30" (or "last 30–45")
    where runs had fewer episodes."""
    windows = sorted({r.window for v in variants for r in v.runs}) or [MEAN_WINDOW]
    return f"last {windows[0]}" if len(windows) == 1 else f"last {windows[0]}–{windows[-1]}"


def section_title(entry: dict[str, Any], name: str) -> str:
    """An experiment's title, with the --set overrides it ran under (they change what it measures)."""
    title = entry.get("title", name)
    overrides = entry.get("set") or {}
    return f"{title} (with --set {format_value(overrides)})" if overrides else title


def summary_paragraph(name: str, spec: dict[str, Any], variants: list[VariantStats]) -> list[str]:
    """Sentences: the winner with its numbers, then each claim with its verdict."""
    lines = []
    best, why = rank(variants)
    if best is None:
        lines.append("No completed runs yet." if why == "no completed runs yet"
                     else f"Winner: **cannot tell** ({why}).")
    else:
        lo, hi = best.ci
        solved = int((best.test >= SOLVED_AT).sum())
        lines.append(f"Winner: **{best.label}** with a test IQM of {num_text(best.iqm)}, 95% CI {num_text(lo)} to "
                     f"{num_text(hi)} over {seeds_text(len(best.test))}, above every other variant's interval "
                     f"({solved}/{len(best.test)} runs solved, test mean ≥ 200).")
    if spec.get("paper_says"):
        lines.append(f"The paper says: “{spec['paper_says']}”")
    source = "The paper's findings" if spec.get("paper") else "Our expectations"
    checked = judged_findings(spec, variants)
    if checked:
        lines.append(f"{source}, checked against these numbers:")
        lines += [f"- {claim}: **{verdict}** ({evidence})." for claim, verdict, evidence in checked]
    for x, y, seeds in alike_variants(variants):
        lines.append(f"Trained alike: {x} and {y} ran the same training and test, episode for episode, on "
                     f"{'each seed' if len(seeds) > 1 else 'the seed'} both have ({', '.join(map(str, seeds))}): "
                     "the setting between them never took effect in these runs, so no number of seeds can tell "
                     "them apart.")
    return lines


def judged_findings(spec: dict[str, Any], variants: list[VariantStats]) -> list[tuple[str, str, str]]:
    """Each of the spec's claims as (claim, verdict, evidence), in the spec's order."""
    return [(finding["claim"], *check_finding(finding, variants)) for finding in spec.get("findings") or []]


VERDICT_ORDER = (HOLDS, DOES_NOT_HOLD, CANNOT_TELL)


def paper_findings(data: dict[str, dict[str, Any]]) -> list[tuple[str, str, str]]:
    """(experiment title, claim, verdict) for each finding of each paper experiment in ``data``
    (:func:`collect`'s), in the report's order; one's own experiments are left out."""
    return [(section_title(item["entry"], name), claim, verdict) for name, item in data.items()
            if item["entry"].get("spec", {}).get("paper")
            for claim, verdict, _ in judged_findings(item["entry"]["spec"], item["variants"])]


def findings_headline(data: dict[str, dict[str, Any]],
                      findings: list[tuple[str, str, str]] | None = None) -> tuple[str, dict[str, int]]:
    """One sentence counting the paper's findings by verdict (``findings``: :func:`paper_findings`
    of ``data``, if already judged), e.g. "Of the paper's 25 findings, 3 hold here, 1 does not
    hold and 21 cannot tell.", and the counts {verdict: n}; ("", {}) without a paper experiment."""
    verdicts = [verdict for _, _, verdict in (paper_findings(data) if findings is None else findings)]
    if not verdicts:
        return "", {}
    counts = {v: verdicts.count(v) for v in VERDICT_ORDER}
    words = {HOLDS: ("holds", "hold"), DOES_NOT_HOLD: ("does not hold", "do not hold")}
    parts = [f"{counts[HOLDS]} {words[HOLDS][counts[HOLDS] != 1]} here",
             f"{counts[DOES_NOT_HOLD]} {words[DOES_NOT_HOLD][counts[DOES_NOT_HOLD] != 1]}",
             f"{counts[CANNOT_TELL]} cannot tell"]
    n = len(verdicts)
    return f"Of the paper's {n} finding{'s' if n != 1 else ''}, {parts[0]}, {parts[1]} and {parts[2]}.", counts


VERDICT_COLOURS = {HOLDS: "#2e8b3e", DOES_NOT_HOLD: "#c8302c", CANNOT_TELL: "#c4c4c4"}
VERDICT_TEXT = {HOLDS: "white", DOES_NOT_HOLD: "white", CANNOT_TELL: "#222222"}
COUNTS_KEY = "lunar-dqn verdicts"  # the PNG text chunk that says what the findings figure counts


def fig_findings(findings: list[tuple[str, str, str]], headline: str, path: Path) -> dict[str, int]:
    """The paper's findings at a glance: a row per experiment, a cell per finding coloured by its
    verdict and numbered as the findings table below it; the headline on top, a legend with the
    counts. Returns the counts drawn {verdict: n}, which the PNG also keeps (``COUNTS_KEY``)."""
    import json

    plt = pyplot()
    titles = list(dict.fromkeys(title for title, _, _ in findings))
    widest = max(sum(t == title for t, _, _ in findings) for title in titles)
    fig, ax = plt.subplots(figsize=(10, 0.42 * len(titles) + 1.5), layout="constrained")
    drawn = dict.fromkeys(VERDICT_ORDER, 0)
    placed = dict.fromkeys(titles, 0)
    for number, (title, _, verdict) in enumerate(findings, start=1):
        row, col = titles.index(title), placed[title]
        placed[title] += 1
        drawn[verdict] += 1
        ax.barh(row, 0.92, left=col + 0.04, height=0.78, color=VERDICT_COLOURS[verdict])
        ax.text(col + 0.5, row, str(number), ha="center", va="center", fontsize=10, color=VERDICT_TEXT[verdict])
    for row, title in enumerate(titles):
        held = sum(t == title and v == HOLDS for t, _, v in findings)
        ax.text(widest + 0.15, row, f"{held} of {placed[title]} hold", va="center", fontsize=9, color="#444444")
    ax.set_yticks(range(len(titles)), titles, fontsize=9)
    ax.set_ylim(len(titles) - 0.5, -0.5)
    ax.set_xlim(0, widest + 1.3)
    ax.set_xticks([])
    for side in ("top", "right", "bottom", "left"):
        ax.spines[side].set_visible(False)
    ax.tick_params(axis="y", length=0)
    handles = [plt.Rectangle((0, 0), 1, 1, color=VERDICT_COLOURS[v]) for v in VERDICT_ORDER]
    fig.legend(handles, [f"{v} ({drawn[v]})" for v in VERDICT_ORDER], loc="outside upper center", ncol=3,
               fontsize=9, frameon=False, title=headline, title_fontsize=10)
    save_figure(fig, path, dpi=100, metadata={COUNTS_KEY: json.dumps(drawn)})
    return drawn


def fig_run_curve(variant: VariantStats, title: str, path: Path) -> bool:
    """Fig 1 style: the best run's per-episode training reward (grey), its 100-episode mean (red)
    and its first test trial (blue, top axis)."""
    runs = [r for r in variant.runs if r.test_mean is not None] or variant.runs
    if not runs:
        return False
    run = max(runs, key=lambda r: r.test_mean if r.test_mean is not None else -math.inf)
    plt = pyplot()
    from matplotlib.ticker import MaxNLocator

    fig, ax = plt.subplots(figsize=(8, 5), layout="constrained")
    x = np.arange(1, len(run.train_rewards) + 1)
    ax.plot(x, run.train_rewards, color="0.65", linewidth=0.6, label="training reward per episode")
    ax.plot(x, rolling_mean(run.train_rewards, MEAN_WINDOW), color="tab:red", linewidth=1.5,
            label="100-episode mean training reward")
    ax.axhline(SOLVED_AT, color="tab:green", linestyle="--", linewidth=0.8, label="solved (200)")
    ax.set_xlabel("training episode")
    ax.set_ylabel("reward per episode")
    handles, labels = ax.get_legend_handles_labels()
    if run.test_rewards:
        top = ax.twiny()
        trial = run.test_rewards[0]
        top.plot(np.arange(1, len(trial) + 1), trial, color="tab:blue", linewidth=1.0, marker=".", markersize=3,
                 label="test reward per episode (one trial, greedy)")
        top.set_xlabel("test episode (top axis)", color="tab:blue")
        top.tick_params(axis="x", colors="tab:blue")
        top.xaxis.set_major_locator(MaxNLocator(integer=True))
        h2, l2 = top.get_legend_handles_labels()
        handles, labels = handles + h2, labels + l2
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    test = f"test mean {run.test_mean:.1f}" if run.test_mean is not None else "diverged"
    # the caption (``title``) goes under the figure in the report; the figure says what it adds
    ax.set_title(f"{variant.label}: the best of {len(variant.runs)} run{'s' if len(variant.runs) != 1 else ''} "
                 f"(seed {run.seed}, {test})", fontsize=10)
    fig.legend(handles, labels, loc="outside lower center", ncol=2, fontsize=8, frameon=False)
    save_figure(fig, path, dpi=100)
    return True


def fig_box(variants: list[VariantStats], extras: list[VariantStats], title: str, path: Path) -> bool:
    """Fig 3 style: box plots per variant of each run's last-100 training mean and its test mean."""
    shown = [v for v in variants + extras if v.runs]
    if not shown:
        return False
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(max(8, 0.9 * len(shown) + 4), 4.8), sharey=True, layout="constrained")
    labels = [v.label for v in shown]
    slanted = len(labels) > 4 or sum(len(label) for label in labels) > 40
    panels = ((f"mean reward of the {last_label(shown)} training episodes",
               [[r.last100 for r in v.runs] for v in shown]),
              ("test mean reward (greedy, every test episode)", [list(v.test) for v in shown]))
    for ax, (ylabel, data) in zip(axes, panels, strict=True):
        safe = [d if len(d) else [np.nan] for d in data]
        box = ax.boxplot(safe, patch_artist=True)
        ax.set_xticks(range(1, len(labels) + 1), labels, rotation=45 if slanted else 0,
                      ha="right" if slanted else "center", fontsize=8)
        for i, patch in enumerate(box["boxes"]):
            patch.set_facecolor("tab:orange" if i >= len(variants) else "tab:blue")
            patch.set_alpha(0.45)
        ax.axhline(SOLVED_AT, color="tab:green", linestyle="--", linewidth=0.8)
        ax.set_title(ylabel, fontsize=9)
        ax.set_xlabel("variant" + (" (orange: from another experiment)" if extras else ""), fontsize=8)
    axes[0].set_ylabel("reward (one value per run)")
    save_figure(fig, path, dpi=100)   # no suptitle: the caption (``title``) is under the figure in the report
    return True


def fig_mean_curves(variants: list[VariantStats], title: str, path: Path) -> bool:
    """The 100-episode mean training reward per variant (median over its seeds)."""
    shown = [v for v in variants if v.runs]
    if not shown:
        return False
    plt = pyplot()
    from matplotlib.ticker import MaxNLocator

    fig, ax = plt.subplots(figsize=(8, 5), layout="constrained")
    colors = plt.get_cmap("viridis")(np.linspace(0, 0.9, len(shown)))
    for v, color in zip(shown, colors, strict=True):
        curves = [rolling_mean(r.train_rewards, MEAN_WINDOW) for r in v.runs if len(r.train_rewards)]
        if not curves:
            continue
        n = min(len(c) for c in curves)
        ax.plot(np.arange(1, n + 1), np.median([c[:n] for c in curves], axis=0), color=color, linewidth=1.3,
                label=v.label)
    ax.axhline(SOLVED_AT, color="tab:green", linestyle="--", linewidth=0.8, label="solved (200)")
    ax.set_xlabel("training episode")
    ax.set_ylabel("100-episode mean training reward\n(median over seeds)")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    fig.legend(fontsize=7, ncol=min(4, len(shown) + 1), loc="outside lower center", frameon=False)
    save_figure(fig, path, dpi=100)   # no title: the caption (``title``) is under the figure in the report
    return True


def header(variants: list[VariantStats]) -> tuple[str, ...]:
    """The columns of an experiment's table; the training mean's says how many episodes it covers."""
    return ("variant", "runs", "test IQM [95% CI]", "median", "min – max", f"{last_label(variants)} train (IQM)",
            "episodes to 200", "env steps to 200", "wall s")


def counts_line(variants: list[VariantStats]) -> str:
    """What was actually trained, e.g. "6 runs completed (of 12 planned): 6 variants × 1 seed"."""
    done = sum(len(v.runs) for v in variants)
    planned = sum(v.expected for v in variants)
    per = sorted({len(v.runs) for v in variants})
    seeds = seeds_text(per[0]) if len(per) == 1 else f"{per[0]}–{per[-1]} seeds"
    of = f" (of {planned} planned)" if planned != done else ""
    diverged = sum(v.diverged for v in variants)
    return (f"{done} run{'s' if done != 1 else ''} completed{of}: {len(variants)} variant"
            f"{'s' if len(variants) != 1 else ''} × {seeds}" + (f", {diverged} diverged" if diverged else "") + ".")


def table_rows(variants: list[VariantStats]) -> list[list[str]]:
    rows = []
    for v in variants:
        lo, hi = v.ci
        n = len(v.test)
        test = ("–" if not n else f"{num_text(v.iqm)} (1 seed: no interval)" if n == 1
                else f"{num_text(v.iqm)} ({n} seeds: their range, not an interval)" if n < MIN_SEEDS_CLAIM
                else f"{num_text(v.iqm)} [{num_text(lo)}, {num_text(hi)}]")
        runs = f"{len(v.runs)}/{v.expected}" + (f" ({v.diverged} diverged)" if v.diverged else "")
        reached = f" ({v.reached}/{len(v.runs)})" if v.runs else ""
        walls = [r.wall_s for r in v.runs if np.isfinite(r.wall_s)]
        rows.append([v.label, runs, test,
                     num_text(float(np.median(v.test))) if len(v.test) else "–",
                     f"{num_text(float(v.test.min()))} – {num_text(float(v.test.max()))}" if len(v.test) else "–",
                     num_text(v.last100_iqm),
                     (steps_text(v.median_solve()) + reached) if v.runs else "–",
                     (steps_text(v.median_solve("env_steps")) + reached) if v.runs else "–",
                     f"{np.median(walls):.0f}" if walls else "–"])
    return rows


def write_report(out: str | Path) -> dict[str, Any]:
    """Write DIR/report.md, DIR/report.html and DIR/figures/*.png; return what was written."""
    out = Path(out)
    data = collect(out)
    sections = [_section(out, data, name, item) for name, item in data.items()]
    glance = _glance(out, data)
    blocks = [("h1", "Experiment report"), ("md", f"Directory `{out}`, written {datetime.now():%Y-%m-%d %H:%M}."),
              *glance.blocks, ("p", _protocol(out, data)), *(block for block, _ in sections)]
    return {**reports.write(out, "lunar-dqn experiment report", blocks),
            "figures": ([glance.figure] if glance.figure else []) + [path for _, figs in sections for path in figs],
            "headline": glance.headline, "verdicts": glance.counts}


def _section(out: Path, data: dict[str, dict[str, Any]], name: str, item: dict[str, Any]) -> tuple[Block, list[Path]]:
    """An experiment's section of the report: its table, the paper's numbers beside ours, the
    paragraph of its winner and findings, its figures; and the figures drawn."""
    entry, variants = item["entry"], item["variants"]
    spec = entry.get("spec", {})
    title = section_title(entry, name)
    figures = _figures(out, data, name, spec, title)
    description = ". ".join(x for x in (spec.get("description", "").rstrip(". "), counts_line(variants)) if x)
    beside = paper_numbers.rows(name, variants) if spec.get("paper") else []
    blocks = [("h2", title), ("p", f"`{name}`: {description}" if description else f"`{name}`"),
              ("table", [list(header(variants)), *table_rows(variants)]),
              *([("p", PAPER_NUMBERS_TITLE), ("table", beside)] if beside else []),
              ("p", "\n".join(summary_paragraph(name, spec, variants))),
              *(("figure", path, caption) for path, caption in figures)]
    return ("section", name, blocks), [path for path, _ in figures]


def _figures(out: Path, data: dict[str, dict[str, Any]], name: str, spec: dict[str, Any],
             title: str) -> list[tuple[Path, str]]:
    """The figures the spec of experiment ``name`` asks for (default: the box plot and the
    learning speed), drawn into DIR/figures/, with their captions; one with nothing to draw is left out."""
    variants = data[name]["variants"]
    figures = []
    for i, fig in enumerate(spec.get("figures") or [{"kind": "box"}, {"kind": "mean_curves"}]):
        kind = fig["kind"]
        prefix = f"{fig['paper_figure']} — " if fig.get("paper_figure") else ""
        path = out / FIGURES / f"{name}-{i}-{kind}.png"
        if kind == "run_curve":
            variant = next((v for v in variants if v.label == fig.get("variant")), None)
            caption = f"{prefix}{title}: {fig.get('variant')}, a run's training and test rewards"
            made = variant is not None and fig_run_curve(variant, caption, path)
        elif kind == "box":
            extras = []
            for extra in fig.get("extra") or []:
                other = data.get(extra.get("experiment"), {}).get("variants", [])
                extras += [v for v in other if v.label == extra.get("variant") and v.runs]
            caption = f"{prefix}{title}: {last_label(variants)} training mean and test mean per run"
            fewest = min((len(v.runs) for v in variants if v.runs), default=0)
            if 0 < fewest < MIN_SEEDS_CLAIM:
                caption += (f" (as few as {fewest} run{'s' if fewest != 1 else ''} a variant: a box of so few "
                            "points shows them, no spread)")
            made = fig_box(variants, extras, caption, path)
        else:
            caption = f"{title}: learning speed per variant"
            made = fig_mean_curves(variants, caption, path)
        if made:
            figures.append((path, caption))
    return figures


GLANCE_TITLE = "The paper's findings at a glance"
GLANCE_FIGURE = "findings.png"
GLANCE_NUMBERS = "The numbers the paper states, beside ours:"


class Glance(NamedTuple):
    """The top of the report: the headline, its counts, the findings figure and the blocks that
    show them (the findings figure, the paper's stated numbers beside ours, the findings table)."""

    headline: str
    counts: dict[str, int]
    figure: Path | None
    blocks: list[Block]


def _glance(out: Path, data: dict[str, dict[str, Any]]) -> Glance:
    """The paper's findings judged, counted, drawn (DIR/figures/findings.png) and tabled, with the
    numbers the paper states (:func:`paper_numbers.glance_rows`); empty without a paper experiment."""
    findings = paper_findings(data)
    headline, counts = findings_headline(data, findings)
    if not headline:
        return Glance("", {}, None, [])
    path = out / FIGURES / GLANCE_FIGURE
    drawn = fig_findings(findings, headline, path)
    caption = (f"The paper's {len(findings)} findings by experiment, a cell each coloured by its verdict here "
               f"({drawn[HOLDS]} green: holds; {drawn[DOES_NOT_HOLD]} red: does not hold; {drawn[CANNOT_TELL]} "
               "grey: cannot tell) and numbered as in the table below")
    table = [["#", "experiment", "the paper's finding", "verdict here"],
             *([str(i), *row] for i, row in enumerate(findings, start=1))]
    paper = {name: item["variants"] for name, item in data.items() if item["entry"].get("spec", {}).get("paper")}
    beside = paper_numbers.glance_rows(paper)
    return Glance(headline, counts, path, [
        ("section", "findings", [("h2", GLANCE_TITLE),
                                 ("p", f"{headline} The evidence for each is in its experiment's section."),
                                 ("figure", path, caption),
                                 *([("p", GLANCE_NUMBERS), ("table", beside)] if beside else []), ("table", table)]),
        ("h2", PROTOCOL_TITLE)])


PAPER_NUMBERS_TITLE = "The paper's own numbers for these variants, beside ours:"
PROTOCOL_TITLE = "How every run was tested"


def _protocol(out: Path, data: dict[str, dict[str, Any]]) -> str:
    for item in data.values():
        for v in item["variants"]:
            for r in v.runs:
                test = rundir.read_test(out / RUNS / r.id)["agents"][0]
                if "trials" in test:
                    trials = f"{test['trials']} trial{'s' if test['trials'] != 1 else ''}"  # not "1 trials"
                    return (f"Test of every run: {trials} × {test['episodes_per_trial']} episodes at "
                            f"ε = {test['epsilon']:g} on environment seeds that training never used. Statistics "
                            "over seeds: interquartile mean (IQM) with a 95% bootstrap interval (2000 resamples of "
                            "the seeds; one task, so stratified = plain). Episodes to 200: median over runs until "
                            "the 100-episode training mean first reached 200 (a run that never did counts as "
                            "never; in brackets, how many did). Wall time: seconds until the run's training ended, "
                            "inside the population it shared." + _against_the_paper(out, data, test))
    return "No completed runs yet."


# The paper's test as its code ran it (docs: FACTS, "The paper's published code"), and its logs'
# mean episode length for its best 256/128 model.
PAPER_TEST = {"trials": 10, "episodes_per_trial": 100, "epsilon": 0.0, "tested_weights": "last", "time_limit": 1000}
PAPER_BEST_EPISODE_STEPS = 196


def _against_the_paper(out: Path, data: dict[str, dict[str, Any]], test: dict[str, Any]) -> str:
    """Where this report's test differs from the paper's, in sentences (empty without a paper
    experiment): the protocol from a tested run, the mean episode length of the runs of the
    paper's own 256/128 configuration (its ``paper`` preset, any seed) against the paper's logs."""
    if not any(item["entry"].get("spec", {}).get("paper") for item in data.values()):
        return ""
    from lunar_dqn.apps.experiments.specs import run_id
    from lunar_dqn.config import make_config

    run = next(r for item in data.values() for v in item["variants"] for r in v.runs
               if "trials" in rundir.read_test(out / RUNS / r.id)["agents"][0])
    config = rundir.load_configs(out / RUNS / run.id)[0]
    ours = {"trials": test["trials"], "episodes_per_trial": test["episodes_per_trial"], "epsilon": test["epsilon"],
            "tested_weights": "last" if test.get("tested_weights", "last") == "last" else "best evaluation's",
            "time_limit": int(config.env_kwargs.get("max_episode_steps", 1000))}
    same = [k for k in PAPER_TEST if ours[k] == PAPER_TEST[k]]
    names = {"trials": "trials", "episodes_per_trial": "episodes a trial", "epsilon": "ε", "tested_weights":
             "tested weights", "time_limit": "time limit"}
    differs = [f"{names[k]} {ours[k]} (the paper: {PAPER_TEST[k]})" for k in PAPER_TEST if k not in same]
    runs = {r.id: r for item in data.values() for v in item["variants"] for r in v.runs}
    defaults = [runs[i] for i in {run_id(make_config("paper", overrides={"seed": s})) for s in range(64)} if i in runs]
    lengths = [rundir.read_test(out / RUNS / r.id)["agents"][0].get("mean_length") for r in defaults]
    lengths = [x for x in lengths if x is not None]
    text = (" Against the paper's own test (its published code): the same "
            + ", ".join(names[k] for k in same) + (f"; but {'; '.join(differs)}" if differs else "")
            + f"; {config.env_id} (Gymnasium 1.x; the paper ran gym's LunarLander-v2, which no longer runs) with "
            "fixed reset seeds that training never draws, where the paper's test env was unseeded; and every run "
            "is reported with the IQM over seeds, where the paper plotted the better of its two trainings per "
            "value (experiments 2-4).")
    if lengths:
        text += (f" The {len(lengths)} runs of the paper's 256/128 configuration here tested at "
                 f"{np.mean(lengths):.0f} steps an episode on average (the paper's best model: about "
                 f"{PAPER_BEST_EPISODE_STEPS}).")
    return text + _hovering(out, list(runs.values()))


PAPER_HOVERING = "1 in 11"  # the paper's logs: 256/128 trainings whose final weights hovered in part of the test


HOVER_SHARE = 0.05  # "hovers in part of the test": at least this share of its episodes ran to the time limit


def _hovering(out: Path, runs: list[RunResult]) -> str:
    """How often the tested weights of a 256/128 run hover in part of the test (at least
    :data:`HOVER_SHARE` of its test episodes run to the time limit; and how many have any such
    episode), from the test's episode lengths where test.json keeps them."""
    counted = hovering = any_episode = unrecorded = solved = solved_hovering = 0
    for run in runs:
        if run.test_mean is None or list(rundir.load_configs(out / RUNS / run.id)[0].hidden_sizes) != [256, 128]:
            continue
        test = rundir.read_test(out / RUNS / run.id)["agents"][0]
        if "at_time_limit" not in test:
            unrecorded += 1
            continue
        counted += 1
        hovering += test["at_time_limit"] >= HOVER_SHARE
        any_episode += test["at_time_limit"] > 0
        if run.test_mean >= SOLVED_AT:  # the paper's 1 in 11 is of trainings that land
            solved += 1
            solved_hovering += test["at_time_limit"] >= HOVER_SHARE
    if not counted and not unrecorded:
        return ""
    text = (f" Hovering: of the {counted} tested 256/128 runs whose test kept its episode lengths, {hovering} ran "
            f"{HOVER_SHARE:.0%} or more of their test episodes to the time limit and {any_episode} at least one; "
            f"of the {solved} whose test solved, {solved_hovering} hovered in {HOVER_SHARE:.0%} or more "
            f"(the paper's logs: {PAPER_HOVERING} hovered in part of the test)") if counted \
        else " Hovering in the test: not counted yet"
    return text + (f"; {unrecorded} run{'s' if unrecorded != 1 else ''} tested before test.json kept episode "
                   "lengths, not counted." if unrecorded else ".")
