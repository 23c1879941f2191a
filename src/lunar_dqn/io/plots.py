"""Figures of a run: the learning curve in the paper's style (Fig 1), with what decided the test."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from lunar_dqn.core.stats import MEAN_WINDOW, SOLVED_AT
from lunar_dqn.io import rundir


def rolling_mean(values: np.ndarray, window: int = MEAN_WINDOW) -> np.ndarray:
    """Mean of the last ``window`` values at each index (fewer at the start)."""
    sums = np.cumsum(np.insert(values, 0, 0.0))
    idx = np.arange(1, len(values) + 1)
    lo = np.maximum(idx - window, 0)
    return (sums[idx] - sums[lo]) / (idx - lo)


def tested_points(episodes: dict[int, dict[str, np.ndarray]], evaluations: dict[int, dict[str, np.ndarray]],
                  test: dict[str, Any] | None) -> dict[int, tuple[float, float | None]]:
    """Where each agent's tested weights come from: {agent: (training episode, evaluation mean or
    None)}, from test.json's ``tested_env_step`` (the best evaluation's, or the last step)."""
    out: dict[int, tuple[float, float | None]] = {}
    for entry in (test or {}).get("agents", []):
        k, step = entry.get("agent"), entry.get("tested_env_step")
        if k not in episodes or step is None:
            continue
        ev = evaluations.get(k)
        if ev is not None and len(ev["env_steps"]) and (ev["env_steps"] == step).any():
            i = int(np.nonzero(ev["env_steps"] == step)[0][0])
            out[k] = (float(ev["episodes"][i]) - 1, float(ev["mean_reward"][i]))
        else:   # the last weights: after the last episode
            out[k] = (float(episodes[k]["episode"][-1]), None)
    return out


def learning_curve(episodes_csv: Path, out: Path, test: dict[str, Any] | None = None) -> None:
    """Write :func:`curve_figure` of the run whose episodes.csv is ``episodes_csv`` to ``out``
    (atomically); ``test`` is the run's test.json content if it is not written yet."""
    save_figure(curve_figure(episodes_csv, test), out)


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the Agg backend: figures drawn to files, no display needed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig: Any, path: Path, **savefig: Any) -> None:
    """Write ``fig`` as a PNG beside ``path`` (its folder created), rename it into place, close it."""
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, **savefig)
    plt.close(fig)
    tmp.replace(path)


TAB10_NOT_GREEN = (0, 1, 3, 4, 5, 6, 8, 9, 7)
MAX_LEGEND_AGENTS = 12  # more agents than this share one legend entry
ONE_AGENT = {"reward": "0.7", "mean": "tab:red", "evaluation": "tab:blue", "tested": "tab:purple"}


def agent_colours(agents: list[int]) -> dict[int, Any]:
    """One colour per agent: matplotlib's tab10 without its green (the solved line's) for up to 9,
    then a continuous map."""
    import matplotlib

    agents = sorted(agents)
    if len(agents) <= len(TAB10_NOT_GREEN):
        tab10 = matplotlib.colormaps["tab10"]
        return {k: tab10(TAB10_NOT_GREEN[i]) for i, k in enumerate(agents)}
    cmap = matplotlib.colormaps["viridis"]
    return {k: cmap(i / (len(agents) - 1)) for i, k in enumerate(agents)}


Colour = Callable[[int, str], Any]  # (agent, kind of line: a key of ONE_AGENT) -> its colour


def curve_figure(episodes_csv: Path, test: dict[str, Any] | None = None) -> Any:
    """The run's learning curve (a matplotlib Figure): per-episode training reward (thin), its
    100-episode mean (thick), the periodic greedy evaluations (dots, from evaluations.csv beside
    it) and where the tested weights were taken (a star on the best evaluation, or a dotted line
    at the last episode; from ``test`` or test.json beside it). One agent is drawn in grey, red,
    blue and purple; several agents each in their own colour, with a legend entry per agent
    (seed and test mean where known) and one for each kind of line. The legend sits below the
    axes, off the data."""
    from matplotlib.lines import Line2D
    from matplotlib.ticker import MaxNLocator

    plt = pyplot()

    folder = episodes_csv.parent
    data, evaluations = rundir.read_episodes(folder), rundir.read_evaluations(folder)
    if test is None and (folder / rundir.TEST).is_file():
        test = rundir.read_test(folder)
    entries = {e.get("agent"): e for e in (test or {}).get("agents", [])}
    fig, ax = plt.subplots(figsize=(8, 5), dpi=100, layout="constrained")
    many = len(data) > 1
    colours = agent_colours(list(data))

    def colour(agent: int, kind: str) -> Any:
        return colours[agent] if many else ONE_AGENT[kind]

    means = _draw_training(ax, data, entries, colour, many)
    _draw_evaluations(ax, {k: ev for k, ev in evaluations.items() if k in data}, colour, many)
    kinds = _draw_tested(ax, tested_points(data, evaluations, test), colour, many)
    # the env's own threshold, as the test judged it (test.json's solved_at), else LunarLander's
    solved = next((float(e["solved_at"]) for e in entries.values() if "solved_at" in e), SOLVED_AT)
    solved_label = f"solved ({solved:g})"
    ax.axhline(solved, color="tab:green", linestyle="--", linewidth=0.8, label=None if many else solved_label)
    handles = None  # one agent: the lines' own labels
    if many:  # a key to the kinds of line, in grey, then one entry per agent in its colour
        if len(means) > MAX_LEGEND_AGENTS:
            means = [Line2D([], [], color=colours[min(data)], linewidth=1.4,
                            label=f"agents {min(data)}-{max(data)}, one colour each")]
        handles = [*_key(bool(evaluations), kinds, solved_label), *means]
    fig.legend(handles=handles, loc="outside lower center", ncol=3, fontsize=8, frameon=False)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("training episode")
    ax.set_ylabel("reward per episode")
    ax.set_title(f"Learning curve, {len(data)} agent{'s' if len(data) != 1 else ''}", fontsize=10)
    return fig


def _draw_training(ax: Any, data: dict[int, dict[str, np.ndarray]], entries: dict[int, dict[str, Any]],
                   colour: Colour, many: bool) -> list[Any]:
    """Each agent's training reward per episode (thin) and 100-episode mean (thick), from ``data``
    (episodes.csv's columns by agent); returns the mean lines, named with the seed and test mean of
    ``entries`` (test.json's, by agent)."""
    means = []
    for agent, cols in sorted(data.items()):
        ax.plot(cols["episode"], cols["reward"], color=colour(agent, "reward"), linewidth=0.5,
                alpha=0.35 if many else 0.6, label=None if many else "training reward per episode")
        entry = entries.get(agent, {})
        name = f"agent {agent}" + (f", seed {entry['seed']}" if "seed" in entry else "") + (
            f", test {entry['mean']:.1f}" if isinstance(entry.get("mean"), int | float) else "")
        (line,) = ax.plot(cols["episode"], rolling_mean(cols["reward"]), color=colour(agent, "mean"),
                          linewidth=1.4, label=name if many else "100-episode mean")
        means.append(line)
    return means


def _draw_evaluations(ax: Any, evaluations: dict[int, dict[str, np.ndarray]], colour: Colour, many: bool) -> None:
    """Each agent's periodic greedy evaluations (evaluations.csv's columns by agent): their means
    as dots, at the training episode each came after."""
    for agent, ev in sorted(evaluations.items()):
        # an evaluation after n finished episodes sits at the last of them (episodes count from 0)
        ax.plot(ev["episodes"] - 1, ev["mean_reward"], color=colour(agent, "evaluation"), linewidth=0.8,
                marker="o", markersize=3.5, linestyle="--" if many else "-",
                label=None if many else "greedy evaluation (mean)")


def _draw_tested(ax: Any, tested: dict[int, tuple[float, float | None]], colour: Colour, many: bool) -> list[str]:
    """Where each agent's tested weights were taken (:func:`tested_points`): a dotted line at the episode,
    a star on the best evaluation; returns each agent's kind ("best evaluation" or "last")."""
    kinds: list[str] = []
    for agent, (x, y) in sorted(tested.items()):
        kind = "best evaluation" if y is not None else "last"
        ax.axvline(x, color=colour(agent, "tested"), linestyle=":", linewidth=0.9,
                   label=None if many or kind in kinds else f"tested weights ({kind})")
        kinds.append(kind)
        if y is not None:
            ax.plot([x], [y], marker="*", markersize=13, color=colour(agent, "tested"), markeredgecolor="black",
                    linestyle="none")
    return kinds


def _key(evaluated: bool, kinds: list[str], solved_label: str) -> list[Any]:
    """The legend's key to the kinds of line of several agents, in grey (the solved line green)."""
    from matplotlib.lines import Line2D

    grey = "0.35"
    key = [Line2D([], [], color=grey, linewidth=0.5, label="training reward per episode"),
           Line2D([], [], color=grey, linewidth=1.4, label="100-episode mean")]
    if evaluated:
        key.append(Line2D([], [], color=grey, linewidth=0.8, marker="o", markersize=3.5, linestyle="--",
                          label="greedy evaluation (mean)"))
    for kind in dict.fromkeys(kinds):
        key.append(Line2D([], [], color=grey, linestyle=":", linewidth=0.9,
                          marker="*" if kind == "best evaluation" else None, markersize=10,
                          markeredgecolor="black", label=f"tested weights ({kind})"))
    key.append(Line2D([], [], color="tab:green", linestyle="--", linewidth=0.8, label=solved_label))
    return key
